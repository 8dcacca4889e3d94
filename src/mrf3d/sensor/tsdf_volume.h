#pragma once
// TsdfVolume: a uniform truncated signed distance volume (Curless & Levoy 1996; KinectFusion). Each voxel keeps a
// truncated SDF value and a weight, updated by a weighted running average per integrated depth frame
// (projective SDF along the camera ray, as in seed §4.3.1). Surface extraction by marching cubes; ray casting of
// the zero level set gives the model's vertex and normal maps for frame-to-model ICP.
//
// Layout: flat arrays, x fastest, then y, then z; voxel (i,j,k) has its centre at origin + (i+0.5, j+0.5, k+0.5)·voxel.
// Storage: 4 bytes per voxel (int16 tsdf in units of truncation/32767, uint16 weight in 1/16 observations), plus 3
// bytes of colour once a coloured frame was integrated, plus 1 byte per 8³ brick (the brick was ever updated).
//
// Integration touches only the 8³ bricks that can hold a voxel within ±truncation of an observed depth (found per
// frame by projecting an octree of bricks against a min/max depth pyramid; exact and conservative), and runs the
// exact projective update over every voxel of those bricks, in parallel. Semantics are those of voxel-hashing
// KinectFusion: free-space voxels far in front of the surface, in bricks the truncation band does not reach, are
// not updated. (Open3D's UniformTSDFVolume writes tsdf = +1 into every free voxel in the frustum, which also
// carves away stale surfaces; both agree on the voxels near the observed surface.)
#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

struct TsdfVolumeOptions {
  Eigen::Vector3i dims{256, 256, 256};             // voxels along x, y, z
  float voxel_size = 0.004f;                       // edge length [m]
  Eigen::Vector3f origin{-0.512f, -0.512f, 0.2f};  // world position of the volume's min corner [m]
  float truncation = 0.016f;                       // SDF truncation distance μ [m] (commonly 3–5 voxels)
  float max_weight = 64.0f;                        // cap on the running weight, so old frames fade; in [1, 4095]
  float max_depth = 4.0f;                          // ignore depth beyond this [m]
};

// The model as seen from a camera: per pixel a world-space surface point and normal (NaN where no surface).
struct VertexNormalMap {
  Image<float> vertices;  // 3 channels, world frame
  Image<float> normals;   // 3 channels, world frame, unit
};

class TsdfVolume {
 public:
  // Throws mrf3d::Error on non-positive dims / voxel size / truncation / max depth, a non-finite origin, max_weight
  // outside [1, 4095] or a volume over 4 G voxels.
  explicit TsdfVolume(const TsdfVolumeOptions& options);

  // Integrates one depth frame seen from camera_to_world (a rigid transform). For every updated voxel:
  // sdf = depth(pixel it projects to, rounded) − its camera z; skipped when the depth is invalid (0, NaN, beyond
  // max_depth) or sdf < −truncation; tsdf ← (tsdf·w + min(1, sdf/truncation)) / (w + 1), w ← min(w + 1, max_weight).
  // Throws mrf3d::InputError if the image size does not match the intrinsic, the depth image is not 1-channel,
  // the colour image is not 3-channel of the same size, or the pose is not finite / not rigid.
  // `color` (optional) is averaged into per-voxel colours with the same weights.
  void integrate(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                 const Eigen::Matrix4d& camera_to_world, const ColorImage* color = nullptr);

  // Marching cubes over voxels with weight > 0; vertices in world coordinates, normals from the SDF gradient.
  TriangleMesh extract_triangle_mesh() const;
  // Zero-crossing points (one per voxel edge crossing) with normals.
  PointCloud extract_point_cloud() const;

  // Ray casts the zero level set from a camera (for frame-to-model tracking): per pixel, marches the ray from its
  // volume entry with step 0.8·truncation (jumping over never-updated bricks) until the trilinear tsdf changes sign
  // from + to −, refines the hit by linear interpolation, and takes the normal from the trilinear gradient.
  // NaN where the ray hits nothing. Parallel over rows.
  VertexNormalMap raycast(const PinholeCameraIntrinsic& intrinsic, const Eigen::Matrix4d& camera_to_world) const;

  void reset();  // all voxels back to unobserved

  const TsdfVolumeOptions& options() const noexcept { return options_; }
  std::size_t num_voxels() const noexcept { return tsdf_.size(); }
  // Voxel accessors (for tests): tsdf in units of truncation in [-1, 1], weight 0 = unobserved. Throw
  // mrf3d::Error outside the volume.
  float tsdf(int i, int j, int k) const;
  float weight(int i, int j, int k) const;

  // Raw read-only storage for fast passes (no bounds checks; layout as above, flat index i + nx·(j + ny·k)):
  // stored tsdf (value = tsdf_data()[n] / kTsdfScale), stored weight (0 = unobserved, weight = w / kWeightUnit),
  // and the brick mask over brick_dims() bricks of kBrickSize³ voxels (x fastest; 0 = no voxel inside was ever
  // updated, so every voxel there has weight 0).
  std::span<const std::int16_t> tsdf_data() const noexcept { return tsdf_; }
  std::span<const std::uint16_t> weight_data() const noexcept { return weight_; }
  std::span<const std::uint8_t> brick_mask() const noexcept { return bricks_; }
  const Eigen::Vector3i& brick_dims() const noexcept { return bricks_dims_; }

  static constexpr int kBrickSize = 8;           // edge of the update / skip blocks, in voxels
  static constexpr float kTsdfScale = 32767.0f;  // stored tsdf = round(tsdf · kTsdfScale)
  static constexpr float kWeightUnit = 16.0f;    // stored weight = weight · kWeightUnit

 private:
  TsdfVolumeOptions options_;
  std::size_t index(int i, int j, int k) const noexcept;  // flat voxel index, x fastest
  void check_voxel(int i, int j, int k) const;            // throws mrf3d::Error outside the volume

  std::vector<std::int16_t> tsdf_;        // truncated SDF per voxel, fixed point (see kTsdfScale)
  std::vector<std::uint16_t> weight_;     // accumulated weight per voxel, fixed point (see kWeightUnit)
  std::vector<std::uint8_t> color_;       // 3 bytes per voxel, allocated on first coloured integrate
  Eigen::Vector3i bricks_dims_{0, 0, 0};  // bricks along x, y, z
  std::vector<std::uint8_t> bricks_;      // per brick: 1 once any voxel in it was updated
  Eigen::Vector3i coarse_dims_{0, 0, 0};  // coarse blocks (8³ bricks) along x, y, z
  std::vector<std::uint8_t> coarse_;      // per coarse block: 1 once any brick in it was updated (ray casting skips)
};

}  // namespace mrf3d

#pragma once
// TsdfVolume: a uniform truncated signed distance volume (Curless & Levoy 1996; KinectFusion). Each voxel keeps a
// truncated SDF value and a weight, updated by a weighted running average per integrated depth frame
// (projective SDF along the camera ray, as in seed §4.3.1). Surface extraction by marching cubes; ray casting of
// the zero level set gives the model's vertex and normal maps for frame-to-model ICP.
//
// Layout: flat arrays, x fastest, then y, then z; voxel (i,j,k) has its centre at origin + (i+0.5, j+0.5, k+0.5)·voxel.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

struct TsdfVolumeOptions {
  Eigen::Vector3i dims{256, 256, 256};       // voxels along x, y, z
  float voxel_size = 0.004f;                 // edge length [m]
  Eigen::Vector3f origin{-0.512f, -0.512f, 0.2f};  // world position of the volume's min corner [m]
  float truncation = 0.016f;                 // SDF truncation distance μ [m] (commonly 3–5 voxels)
  float max_weight = 64.0f;                  // cap on the running weight, so old frames fade
  float max_depth = 4.0f;                    // ignore depth beyond this [m]
};

// The model as seen from a camera: per pixel a world-space surface point and normal (NaN where no surface).
struct VertexNormalMap {
  Image<float> vertices;  // 3 channels, world frame
  Image<float> normals;   // 3 channels, world frame, unit
};

class TsdfVolume {
 public:
  // Throws mrf3d::Error on non-positive dims / voxel size / truncation or a volume over 4 G voxels.
  explicit TsdfVolume(const TsdfVolumeOptions& options);

  // Integrates one depth frame seen from camera_to_world. Throws mrf3d::Error if the image size does not match
  // the intrinsic. `color` (optional, same size) is averaged into per-voxel colours when given.
  void integrate(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                 const Eigen::Matrix4d& camera_to_world, const ColorImage* color = nullptr);

  // Marching cubes over voxels with weight > 0; vertices in world coordinates, normals from the SDF gradient.
  TriangleMesh extract_triangle_mesh() const;
  // Zero-crossing points (one per voxel edge crossing) with normals.
  PointCloud extract_point_cloud() const;

  // Ray casts the zero level set from a camera (for frame-to-model tracking).
  VertexNormalMap raycast(const PinholeCameraIntrinsic& intrinsic, const Eigen::Matrix4d& camera_to_world) const;

  void reset();  // all voxels back to unobserved

  const TsdfVolumeOptions& options() const noexcept { return options_; }
  std::size_t num_voxels() const noexcept { return tsdf_.size(); }
  // Voxel accessors (for tests): tsdf in units of truncation in [-1, 1], weight 0 = unobserved.
  float tsdf(int i, int j, int k) const;
  float weight(int i, int j, int k) const;

 private:
  TsdfVolumeOptions options_;
  std::vector<float> tsdf_;             // normalised truncated SDF per voxel
  std::vector<float> weight_;           // accumulated weight per voxel
  std::vector<std::uint8_t> color_;     // 3 bytes per voxel, allocated on first coloured integrate
};

}  // namespace mrf3d

#pragma once
// RaycastingScene: an Embree BVH over one triangle mesh, and rendering of depth / normal / triangle-id images
// from a pinhole camera by casting one ray per pixel centre (coherent packets, parallel over image rows).
// Camera model (Open3D): x right, y down, z forward; pixel (u, v) has its centre at (u, v) and its ray is
// K⁻¹ [u v 1]ᵀ, so the hit distance along that (unnormalised) ray is the z-depth.
#include <Eigen/Core>
#include <cstdint>
#include <memory>

#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// One rendered view. All images have the intrinsic's size.
struct DepthRender {
  PinholeCameraIntrinsic intrinsic;  // the camera the view was rendered with
  DepthImage depth;                  // z-depth in the camera frame (metres, along the optical axis), 0 = miss
  Image<float> normals;              // 3 channels: unit geometric normal in the camera frame, facing the camera
  Image<std::int32_t> triangle_id;   // hit triangle, -1 = miss
};

class RaycastingScene {
 public:
  // Builds the BVH (Embree, high build quality, static scene). Throws mrf3d::Error if the mesh is empty or Embree
  // fails (the Embree error text is in the message).
  explicit RaycastingScene(const TriangleMesh& mesh);
  ~RaycastingScene();
  RaycastingScene(const RaycastingScene&) = delete;
  RaycastingScene& operator=(const RaycastingScene&) = delete;

  // Renders the mesh, transformed by object_to_world, as seen by a camera at camera_to_world. The rays are moved
  // into the object frame, so a turntable (one object_to_world per frame) reuses the same BVH. Both matrices must
  // be finite, affine and invertible (mrf3d::InputError otherwise). Normals are Embree's geometric normals, in the
  // camera frame, unit length, flipped to face the camera; hits on zero-area triangles count as misses.
  DepthRender render(const PinholeCameraIntrinsic& intrinsic, const Eigen::Matrix4d& camera_to_world,
                     const Eigen::Matrix4d& object_to_world = Eigen::Matrix4d::Identity()) const;

  // Distance along each ray to the first hit, +inf on a miss. origins/directions: N×3 (directions need not be
  // unit length; the distance is in units of the direction's length). Throws mrf3d::InputError if the row counts
  // differ or a coordinate is not finite.
  Eigen::VectorXf cast_rays(const Points3f& origins, const Points3f& directions) const;

  const TriangleMesh& mesh() const noexcept { return mesh_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;  // Embree device and scene
  TriangleMesh mesh_;           // the mesh as given (object frame)
};

}  // namespace mrf3d

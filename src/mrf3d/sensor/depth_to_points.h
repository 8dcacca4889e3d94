#pragma once
// Back-projection of a depth image (seed eq. 4.1): p = z · K⁻¹ [u v 1]ᵀ for every valid pixel, optionally keeping
// only points inside an axis-aligned box in camera space (the seed's §4.3.1 segmentation), then transformed by
// camera_to_world.
#include <Eigen/Core>
#include <optional>

#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"

namespace mrf3d {

struct CameraBox {
  Eigen::Vector3f min;  // camera-frame corner [m]
  Eigen::Vector3f max;  // camera-frame corner [m]
};

// Every `stride`-th pixel in x and y.
Points3f depth_to_points(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                         const Eigen::Matrix4d& camera_to_world = Eigen::Matrix4d::Identity(),
                         const std::optional<CameraBox>& box = std::nullopt, int stride = 1);

// Sets to 0 every pixel whose camera-frame point lies outside `box` (segmentation by a 3D box).
DepthImage crop_depth_to_box(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic, const CameraBox& box);

}  // namespace mrf3d

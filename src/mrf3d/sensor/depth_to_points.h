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

// Inputs:
//   depth            one-channel depth [m]; a pixel is valid if its value is finite and > 0
//   intrinsic        K; its width × height must equal the image's
//   camera_to_world  applied to every camera-frame point (finite)
//   box              if given, keep only camera-frame points with min ≤ p ≤ max (inclusive, per axis)
//   stride           use every `stride`-th pixel in x and y (starting at 0), ≥ 1
// Output: one row per kept pixel, in row-major pixel order, in the world frame. Pixel (u, v) is the centre of
// column u, row v: x = (u − cx) z / fx, y = (v − cy) z / fy.
// Throws mrf3d::Error if the sizes differ (naming both), the image is not one-channel, stride < 1, the box has
// min > max or the transform is not finite.
Points3f depth_to_points(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                         const Eigen::Matrix4d& camera_to_world = Eigen::Matrix4d::Identity(),
                         const std::optional<CameraBox>& box = std::nullopt, int stride = 1);

// Inputs as for depth_to_points. Output: a copy of `depth` with every pixel whose camera-frame point lies outside
// `box` (or that is invalid) set to 0. Same errors as depth_to_points.
DepthImage crop_depth_to_box(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic, const CameraBox& box);

}  // namespace mrf3d

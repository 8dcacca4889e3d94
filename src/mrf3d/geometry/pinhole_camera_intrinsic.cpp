#include "mrf3d/geometry/pinhole_camera_intrinsic.h"

#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

PinholeCameraIntrinsic::PinholeCameraIntrinsic(int width, int height, double fx, double fy, double cx, double cy)
    : width_(width), height_(height), fx_(fx), fy_(fy), cx_(cx), cy_(cy) {
  if (width <= 0 || height <= 0)
    throw Error("camera intrinsics: image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is not positive");
  if (!std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) || !std::isfinite(cy) || fx <= 0 || fy <= 0)
    throw Error("camera intrinsics: focal lengths must be positive and all values finite");
}

Eigen::Matrix3d PinholeCameraIntrinsic::matrix() const {
  Eigen::Matrix3d k;
  k << fx_, 0, cx_, 0, fy_, cy_, 0, 0, 1;
  return k;
}

}  // namespace mrf3d

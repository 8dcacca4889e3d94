#pragma once
// PinholeCameraIntrinsic: image size and focal lengths / principal point in pixels, as in Open3D.
#include <Eigen/Core>

namespace mrf3d {

class PinholeCameraIntrinsic {
 public:
  // Kinect v1 / PrimeSense defaults: 640×480, fx = fy = 525, cx = 319.5, cy = 239.5.
  PinholeCameraIntrinsic() = default;
  // Throws mrf3d::Error unless width, height, fx, fy > 0 and all values are finite.
  PinholeCameraIntrinsic(int width, int height, double fx, double fy, double cx, double cy);

  int width() const noexcept { return width_; }
  int height() const noexcept { return height_; }
  double fx() const noexcept { return fx_; }
  double fy() const noexcept { return fy_; }
  double cx() const noexcept { return cx_; }
  double cy() const noexcept { return cy_; }
  Eigen::Matrix3d matrix() const;  // K = [fx 0 cx; 0 fy cy; 0 0 1]

 private:
  int width_ = 640;    // image columns
  int height_ = 480;   // image rows
  double fx_ = 525.0;  // focal length in pixels, x
  double fy_ = 525.0;  // focal length in pixels, y
  double cx_ = 319.5;  // principal point, x
  double cy_ = 239.5;  // principal point, y
};

}  // namespace mrf3d

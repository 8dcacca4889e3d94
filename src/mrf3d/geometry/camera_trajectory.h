#pragma once
// A camera trajectory: one camera-to-world pose per frame (Open3D's .log convention: the matrix maps camera
// coordinates to world coordinates; the extrinsic matrix is its inverse).
#include <Eigen/Core>
#include <vector>

namespace mrf3d {

using CameraTrajectory = std::vector<Eigen::Matrix4d>;

}  // namespace mrf3d

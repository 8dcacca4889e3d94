#pragma once
// Per-point normals by PCA of the k nearest neighbours, each oriented towards `viewpoint` (e.g. the camera).
#include <Eigen/Core>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

Points3f estimate_normals(const Points3f& points, int k, const Eigen::Vector3f& viewpoint);

}  // namespace mrf3d

#pragma once
// Per-point normals by PCA of the k nearest neighbours, each oriented towards `viewpoint` (e.g. the camera).
#include <Eigen/Core>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

class KdTree3f;

// Inputs:
//   points     N×3 positions, finite, N ≥ 3
//   k          neighbours per point (the point itself included), 3 ≤ k; clamped to N
//   viewpoint  every normal n at p is flipped so that n · (viewpoint − p) ≥ 0
// Output: N×3 unit normals, the eigenvector of the smallest eigenvalue of each neighbourhood's covariance.
// Throws mrf3d::Error if N < 3, k < 3, or a coordinate is not finite. Runs in parallel; deterministic.
Points3f estimate_normals(const Points3f& points, int k, const Eigen::Vector3f& viewpoint);

// The same over a kd-tree the caller already built on the points (tree.points()): no second tree.
Points3f estimate_normals(const KdTree3f& tree, int k, const Eigen::Vector3f& viewpoint);

// The same from neighbour lists the caller already has: point i's nearest, nearest first, in
// neighbours[i·stride, i·stride + min(k, N)) (KdTree3f::knn with at least min(k, N) neighbours; the first k of a
// longer list are the k nearest). Throws as above, and if the lists are too short.
Points3f estimate_normals(const Points3f& points, const std::vector<int>& neighbours, int stride, int k,
                          const Eigen::Vector3f& viewpoint);

}  // namespace mrf3d

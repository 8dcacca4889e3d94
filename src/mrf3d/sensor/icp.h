#pragma once
// Rigid registration by point-to-plane ICP (Chen & Medioni 1992; Low 2004 linearisation): each iteration pairs
// every source point with its nearest target point within max_distance, solves the 6×6 normal equations of
// Σ ((R s + t − q) · n_q)², and stops when the update is below the tolerances or the residual stops changing.
#include <Eigen/Core>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

struct IcpOptions {
  int max_iterations = 30;                // Gauss–Newton steps at most (0: only evaluate `initial`)
  double max_distance = 0.05;             // correspondence rejection distance [input units], > 0
  double translation_tolerance = 1e-6;    // stop when |Δt| below this
  double rotation_tolerance = 1e-6;       // stop when |Δθ| [rad] below this
  double relative_rmse_tolerance = 1e-6;  // (0 disables this rule) also stop when 2 steps in a row keep the inlier
                                          // count and do not lower the best RMSE by this fraction; the best pose is
                                          // returned (this ends cycles between correspondence sets)
  int source_stride = 1;  // use every source_stride-th source point (1: all), ≥ 1
};

struct IcpResult {
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();  // maps source into the target frame
  double rmse = 0;          // point-to-plane RMS residual of inlier pairs, at `transform`
  double fitness = 0;       // fraction of (used) source points with a correspondence, at `transform`
  int correspondences = 0;  // inlier pairs at `transform`
  int iterations = 0;       // steps taken
  bool converged = false;   // stopped by tolerance, not by max_iterations or by a lack of correspondences
};

// Inputs:
//   source          N×3 points to move, N ≥ 1
//   target          M×3 points, M ≥ 1
//   target_normals  M×3, one unit normal per target point
//   initial         starting rigid transform (source → target)
//   options         as above
// Output: the refined transform and its quality. When no source point has a target point within max_distance
// (at the start or after a step), ICP stops there and returns the last transform with fitness 0 and
// converged = false — no throw, so callers can try another initial pose. Parallel and deterministic.
// Throws mrf3d::Error on empty inputs, mismatched normals, non-finite values or invalid options.
IcpResult icp_point_to_plane(const Points3f& source, const Points3f& target, const Points3f& target_normals,
                             const Eigen::Matrix4d& initial, const IcpOptions& options);

}  // namespace mrf3d

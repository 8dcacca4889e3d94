#pragma once
// Rigid registration by point-to-plane ICP (Chen & Medioni 1992; Low 2004 linearisation): each iteration pairs
// every source point with its nearest target point within max_distance, solves the 6×6 normal equations of
// Σ ((R s + t − q) · n_q)², and stops when the update is below the tolerances.
#include <Eigen/Core>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

struct IcpOptions {
  int max_iterations = 30;             // Gauss–Newton steps at most
  double max_distance = 0.05;          // correspondence rejection distance [input units]
  double translation_tolerance = 1e-6; // stop when |Δt| below this
  double rotation_tolerance = 1e-6;    // stop when |Δθ| [rad] below this
};

struct IcpResult {
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();  // maps source into the target frame
  double rmse = 0;        // point-to-plane RMS residual of inlier pairs
  double fitness = 0;     // fraction of source points with a correspondence
  int iterations = 0;     // steps taken
  bool converged = false; // stopped by tolerance, not by max_iterations
};

// target_normals: one unit normal per target point.
IcpResult icp_point_to_plane(const Points3f& source, const Points3f& target, const Points3f& target_normals,
                             const Eigen::Matrix4d& initial, const IcpOptions& options);

}  // namespace mrf3d

#pragma once
// The distances of all pairs of a point set, with equal points grouped: a query's matched points are voxel centres,
// so K distinct points stand for n matches and the work is K² square roots instead of n². Shared by the pairwise
// terms' chance level (relative_edge_weights.h: mean_pair_distance) and the distance agreement
// (distance_agreement_weights.h).
#include <Eigen/Core>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

struct PairDistances {
  std::vector<Eigen::Index> group;  // per point: its distinct point (a row of `distance`)
  Eigen::MatrixXd distance;         // K × K distances between the distinct points (zero diagonal)
  double mean = 0;                  // mean distance over the n(n − 1)/2 pairs of points (coinciding pairs count 0)
  double variance = 0;              // their variance (0 for fewer than two points)
};

// Input: points (n × 3). Output: the grouping, the distinct points' distances and the pairs' mean and variance.
PairDistances compute_pair_distances(const Points3f& points);

}  // namespace mrf3d

#pragma once
// The pairwise term that rewards distance agreement (PairwiseTerm::distance_agreement in rtf_index.h): for one
// database model n, over every pair (i, j) of the query's patches,
//     wⁿ_ij = −κ · z(‖pᵢ − pⱼ‖) · z(‖vᵢⁿ − vⱼⁿ‖) / (n − 1),
// where z standardises a distance against all the pairs of its own point set (mean 0, standard deviation 1). A
// model in which patches near each other in the query match near each other, and patches far apart match far
// apart, gets negative weights (H = λI + (1 − λ)W raises its scores); a model whose matches scatter at random
// gets weights of either sign that cancel. Measured on the benchmark (issue 4, split 1): relevant vs irrelevant
// unary candidates are told apart with AUC 0.67–0.71 by this agreement over all pairs, 0.59 by the seed's spread
// ‖vᵢⁿ − vⱼⁿ‖ over the 8-nearest-keypoint graph: a neighbourhood of 8 keypoints mostly lands in one or two voxels.
// With constant unary values μ the first-order score is Σ_i μ_i · (1 + (1 − λ)/λ · κ · r), r the Pearson
// correlation of the two distance sets; the division by n − 1 keeps that independent of the keypoint count.
#include <Eigen/Core>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

// Standardised distances of all pairs of points.
// Input: points (n × 3).
// Output: n × n symmetric Z, Z_ij = (‖pᵢ − pⱼ‖ − m) / σ with m and σ the mean and standard deviation over the pairs
//   i < j; zero diagonal; all zero when n < 2 or every pair is as far apart (σ = 0: no information).
Eigen::MatrixXd standardized_pair_distances(const Points3f& points);

// Inputs: query_z (n × n, standardized_pair_distances of the query's keypoint positions), matched (n × 3, the
//   query patches' matched points in one model), kappa (κ >= 0, the term's weight).
// Output: n × n symmetric W with W_ij = −κ · query_z_ij · Z_ij / (n − 1), Z the matched points' standardised
//   distances; zero diagonal. Throws mrf3d::Error on mismatched sizes or a negative or non-finite κ.
Eigen::MatrixXd distance_agreement_weights(const Eigen::MatrixXd& query_z, const Points3f& matched, double kappa);

}  // namespace mrf3d

#pragma once
// A linear ranking SVM on pairwise differences (Herbrich et al. 2000; Joachims 2002): weights w such that
// wᵀd_p > 0 for every preference p, each given as a difference vector d_p (for a learned distance,
// d_p = features of the farther item − features of the nearer one; for a learned score, the reverse). Each d_p
// becomes two examples, d_p with label +1 and −d_p with label −1, so that both classes exist and the separator
// needs no bias; liblinear's L2-regularised L2-loss SVM in the primal (L2R_L2LOSS_SVC) solves
//     min_w ½‖w‖² + C Σ_p max(0, 1 − wᵀd_p)²  (each pair counted twice),
// a squared-hinge relaxation of the seed's eq. 4.5 (SVM^rank's cutting planes solve the hinge form).
//
// Towards uniform (uniform_scale s > 0): an extra feature s·Σ_j d_pj carries a uniform part α·1 of w almost free
// of the regulariser (it costs (α/s)²), so the SVM penalises only w − α·1: with few preferences a plain ‖w‖²
// pulls every weight to 0 and the ranking onto a few features, while a small C here keeps the uniform weights.
//
// Shared by every system that learns a ranking: the garment Hamming weights (seed §4.4.2) and, to come, the
// exemplar-SVM rank calibration of scene labelling (seed §3.4).
#include <Eigen/SparseCore>
#include <vector>

namespace mrf3d {

struct RankSvmOptions {
  double C = 10;             // penalty on the squared hinge losses
  double eps = 1e-4;         // liblinear's stopping tolerance (0.01 stops far from the optimum at small C)
  double uniform_scale = 0;  // s > 0: regularise w − α·1 with α free (see above); 0: plain ‖w‖²
};

struct RankSvmModel {
  std::vector<double> w;  // one weight per feature (the uniform part α already added in)
  int pairs = 0;          // preferences used (rows of `differences` with a non-zero entry)
};

// Inputs:
//   differences  P × D, one preference per row (rows without a non-zero entry say nothing and are skipped)
//   options      C, the stopping tolerance and the towards-uniform scale
// Output: the model; its w has D entries.
// Throws mrf3d::Error when C or eps is not positive, uniform_scale is negative, D < 1, no row has a non-zero
// entry, or liblinear rejects the problem.
RankSvmModel train_rank_svm(const Eigen::SparseMatrix<double, Eigen::RowMajor>& differences,
                            const RankSvmOptions& options = {});

}  // namespace mrf3d

#include "mrf3d/restore/score_epll_component_flat_tail.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

EpllFlatTailStage prepare_epll_flat_tail_stage(const GaussianMixture& gmm, double beta, int rank) {
  if (!(beta > 0) || !std::isfinite(beta)) throw Error("EPLL flat tail: beta must be positive and finite");
  const int k_count = gmm.size(), d = gmm.dim();
  if (rank < 1 || rank > d)
    throw Error("EPLL flat tail: rank " + std::to_string(rank) + " is not in 1.." + std::to_string(d));
  EpllFlatTailStage stage;
  stage.beta = beta;
  stage.rank = rank;
  stage.head.resize(static_cast<std::size_t>(k_count));
  stage.tail_weight.resize(k_count);
  stage.head_sign.resize(k_count);
  stage.log_norm.resize(k_count);
  const double s = 1.0 / beta, inv_sqrt_d = 1.0 / std::sqrt(double(d));
  tbb::parallel_for(0, k_count, [&](int k) {
    const Eigen::VectorXd& lam = gmm.eigenvalues[static_cast<std::size_t>(k)];  // ascending
    const Eigen::MatrixXd& u = gmm.eigenvectors[static_cast<std::size_t>(k)];
    // The DC direction (smallest eigenvector ∝ 1) is no part of the tail.
    const bool dc_null = d > 1 && std::fabs(u.col(0).sum() * inv_sqrt_d) > 0.999;
    const int first = dc_null ? 1 : 0;        // first tail direction
    const int r = std::min(rank, d - first);  // head directions: d − r .. d − 1
    const int tail = d - first - r;           // tail directions: first .. d − r − 1
    double log_det = dc_null ? std::log(lam(0) + s) : 0.0;
    double w = 0;
    if (tail > 0) {
      const double mean = lam.segment(first, tail).mean();
      w = 1.0 / (mean + s);
      log_det += tail * std::log(mean + s);
    }
    Eigen::MatrixXd head(r, d);
    for (int j = 0; j < r; ++j) {
      const int e = d - r + j;
      log_det += std::log(lam(e) + s);
      // a_j ≤ w with a tail (λ_j ≥ λ̄); without one w = 0 and the head carries a_j itself.
      const double a = 1.0 / (lam(e) + s);
      head.row(j) = std::sqrt(tail > 0 ? std::max(0.0, w - a) : a) * u.col(e).transpose();
    }
    stage.head[static_cast<std::size_t>(k)] = head.cast<float>();
    stage.head_sign(k) = tail > 0 ? -1.0f : 1.0f;
    stage.tail_weight(k) = static_cast<float>(w);
    stage.log_norm(k) = static_cast<float>(std::log(std::max(gmm.weights(k), 1e-300)) - 0.5 * log_det);
  });
  return stage;
}

void score_epll_component_flat_tail(const EpllFlatTailStage& stage, int k,
                                    const Eigen::Ref<const Eigen::MatrixXf>& patches,
                                    const Eigen::Ref<const Eigen::RowVectorXf>& squared_norms,
                                    Eigen::Ref<Eigen::RowVectorXf> scores, Eigen::MatrixXf& work) {
  const auto kk = static_cast<std::size_t>(k);
  work.resize(stage.head[kk].rows(), patches.cols());
  work.noalias() = stage.head[kk] * patches;
  scores = stage.log_norm(k) - 0.5f * (stage.head_sign(k) * work.colwise().squaredNorm().array() +
                                       stage.tail_weight(k) * squared_norms.array());
}

}  // namespace mrf3d

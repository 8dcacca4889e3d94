#include "mrf3d/restore/gmm_split_proposer.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

GmmSplitProposer::GmmSplitProposer(const GaussianMixture& gmm, double beta, GmmSplitProposerOptions options)
    : options_(options) {
  if (!(beta > 0) || !std::isfinite(beta)) throw Error("GmmSplitProposer: beta must be positive and finite");
  if (gmm.size() < 1) throw Error("GmmSplitProposer: empty prior");
  if (options_.pairs < 1 || options_.top_eigenvectors < 1 || options_.thresholds_per_direction < 1 ||
      !std::isfinite(options_.eigenvalue_power) || !(options_.threshold_scale >= 0))
    throw Error(
        "GmmSplitProposer: pairs, top_eigenvectors, thresholds_per_direction must be >= 1, power finite, "
        "threshold_scale >= 0");
  const int k_count = gmm.size(), d = gmm.dim();
  const int top = std::min(options_.top_eigenvectors, d);
  const double s = 1.0 / beta;
  for (int k = 0; k < k_count; ++k) {
    weights_.push_back(gmm.weights(k));
    Eigen::MatrixXf axes(d, top);
    Eigen::VectorXd shifted(top);
    std::vector<double> pick(static_cast<std::size_t>(top));
    for (int i = 0; i < top; ++i) {
      const int col = d - 1 - i;  // eigenvalues ascending: strongest last
      axes.col(i) = gmm.eigenvectors[k].col(col).cast<float>();
      shifted(i) = gmm.eigenvalues[k](col) + s;
      pick[static_cast<std::size_t>(i)] = std::pow(shifted(i), options_.eigenvalue_power);
    }
    axes_.push_back(std::move(axes));
    shifted_.push_back(std::move(shifted));
    pick_.push_back(std::move(pick));
  }
}

void GmmSplitProposer::propose(const NodeSamples& samples, Rng& rng, std::vector<SplitCandidate>& out) const {
  const Eigen::Index m = samples.x.rows();
  const Eigen::Index d = samples.x.cols();
  const int k_count = static_cast<int>(weights_.size());
  if (m < 2 || d != axes_[0].rows()) return;
  // Component weights: node frequencies or π_k.
  std::vector<double> w(static_cast<std::size_t>(k_count), 0.0);
  int nonzero = 0;
  for (int k = 0; k < k_count; ++k) {
    w[static_cast<std::size_t>(k)] = options_.node_weighted && static_cast<int>(samples.histogram.size()) == k_count
                                         ? static_cast<double>(samples.histogram[static_cast<std::size_t>(k)])
                                         : weights_[static_cast<std::size_t>(k)];
    nonzero += w[static_cast<std::size_t>(k)] > 0;
  }
  if (nonzero < 1) return;
  std::discrete_distribution<int> pick_component(w.begin(), w.end());
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  // Projection spread is estimated on at most this many node samples (evenly spaced rows).
  constexpr Eigen::Index kSpreadSamples = 512;
  const Eigen::Index stride = std::max<Eigen::Index>(1, m / kSpreadSamples);
  out.reserve(static_cast<std::size_t>(2 * options_.pairs * options_.thresholds_per_direction));
  for (int pair = 0; pair < options_.pairs; ++pair) {
    const int k1 = pick_component(rng);
    int k2 = pick_component(rng);
    for (int tries = 0; k2 == k1 && nonzero > 1 && tries < 64; ++tries)
      k2 = pick_component(rng);  // without
                                 // replacement
    auto sample_axis = [&](int k) {
      const auto& p = pick_[static_cast<std::size_t>(k)];
      std::discrete_distribution<int> pick_axis(p.begin(), p.end());
      return pick_axis(rng);
    };
    const int i1 = sample_axis(k1), i2 = sample_axis(k2);
    const Eigen::VectorXf a =
        axes_[static_cast<std::size_t>(k1)].col(i1) * static_cast<float>(shifted_[static_cast<std::size_t>(k1)](i1));
    const Eigen::VectorXf b =
        axes_[static_cast<std::size_t>(k2)].col(i2) * static_cast<float>(shifted_[static_cast<std::size_t>(k2)](i2));
    for (int sign = 0; sign < 2; ++sign) {
      Eigen::VectorXf dir = sign == 0 ? Eigen::VectorXf(a - b) : Eigen::VectorXf(a + b);
      const float norm = dir.norm();
      if (!(norm > 1e-12f) || !std::isfinite(norm)) continue;
      dir /= norm;
      float spread = 1.0f;
      if (options_.spread_thresholds) {
        double s1 = 0, s2 = 0;
        Eigen::Index n = 0;
        for (Eigen::Index r = 0; r < m; r += stride, ++n) {
          const double v = samples.x.row(r).dot(dir);
          s1 += v;
          s2 += v * v;
        }
        const double mean = s1 / double(n);
        spread = static_cast<float>(std::sqrt(std::max(0.0, s2 / double(n) - mean * mean)));
      }
      out.push_back({dir, 0.0f});
      for (int t = 1; t < options_.thresholds_per_direction; ++t)
        out.push_back({dir, gauss(rng) * static_cast<float>(options_.threshold_scale) * spread});
    }
  }
}

}  // namespace mrf3d

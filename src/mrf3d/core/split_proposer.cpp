#include "mrf3d/core/split_proposer.h"

#include <algorithm>
#include <numeric>
#include <random>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

RandomObliqueSplitProposer::RandomObliqueSplitProposer(RandomObliqueSplitOptions options) : options_(options) {
  if (options_.num_directions < 0 || options_.num_directions + options_.mean_difference_directions < 1)
    throw Error("RandomObliqueSplitProposer: needs num_directions >= 0 and at least one direction in all, got " +
                std::to_string(options_.num_directions));
  if (options_.thresholds_per_direction < 1)
    throw Error("RandomObliqueSplitProposer: thresholds_per_direction must be >= 1, got " +
                std::to_string(options_.thresholds_per_direction));
  if (options_.mean_difference_directions < 0)
    throw Error("RandomObliqueSplitProposer: mean_difference_directions must be >= 0, got " +
                std::to_string(options_.mean_difference_directions));
  if (options_.nonzeros < 0)
    throw Error("RandomObliqueSplitProposer: nonzeros must be >= 0, got " + std::to_string(options_.nonzeros));
}

void RandomObliqueSplitProposer::propose(const NodeSamples& samples, Rng& rng, std::vector<SplitCandidate>& out) const {
  const Eigen::Index m = samples.x.rows();
  const Eigen::Index d = samples.x.cols();
  if (m < 2 || d < 1) return;
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  std::uniform_int_distribution<Eigen::Index> pick_sample(0, m - 1);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  const int k = options_.nonzeros > 0 ? static_cast<int>(std::min<Eigen::Index>(options_.nonzeros, d)) : 0;
  std::vector<int> coords(static_cast<std::size_t>(d));
  out.reserve(out.size() + static_cast<std::size_t>((options_.num_directions + options_.mean_difference_directions) *
                                                    options_.thresholds_per_direction));
  auto add_thresholds = [&](const Eigen::VectorXf& w, int count) {
    for (int t = 0; t < count; ++t) {
      const float pi = samples.x.row(pick_sample(rng)).dot(w);
      const float pj = samples.x.row(pick_sample(rng)).dot(w);
      const float threshold = pi + unit(rng) * (pj - pi);
      out.push_back({w, -threshold});
    }
  };
  if (options_.mean_difference_directions > 0) {
    // Class means of the node's samples, for the classes present.
    std::vector<std::int32_t> present;
    std::vector<double> weights;
    std::vector<int> slot(samples.histogram.size(), -1);
    for (std::size_t c = 0; c < samples.histogram.size(); ++c)
      if (samples.histogram[c] > 0) {
        slot[c] = static_cast<int>(present.size());
        present.push_back(static_cast<std::int32_t>(c));
        weights.push_back(samples.histogram[c]);
      }
    if (present.size() >= 2) {
      Eigen::MatrixXf means = Eigen::MatrixXf::Zero(d, static_cast<Eigen::Index>(present.size()));
      for (Eigen::Index i = 0; i < m; ++i)
        means.col(slot[static_cast<std::size_t>(samples.labels[static_cast<std::size_t>(i)])]) +=
            samples.x.row(i).transpose();
      for (std::size_t k = 0; k < present.size(); ++k)
        means.col(static_cast<Eigen::Index>(k)) /= static_cast<float>(weights[k]);
      std::discrete_distribution<int> pick_class(weights.begin(), weights.end());
      for (int dir = 0; dir < options_.mean_difference_directions; ++dir) {
        const int a = pick_class(rng);
        int b = pick_class(rng);
        for (int tries = 0; b == a && tries < 64; ++tries) b = pick_class(rng);
        if (b == a) b = (a + 1) % static_cast<int>(present.size());
        const Eigen::VectorXf w = means.col(a) - means.col(b);
        if (!(w.squaredNorm() > 0.0f) || !w.allFinite()) continue;
        out.push_back({w, -0.5f * (means.col(a) + means.col(b)).dot(w)});
        add_thresholds(w, options_.thresholds_per_direction - 1);
      }
    }
  }
  for (int dir = 0; dir < options_.num_directions; ++dir) {
    Eigen::VectorXf w = Eigen::VectorXf::Zero(d);
    if (k == 0) {
      for (Eigen::Index j = 0; j < d; ++j) w[j] = gauss(rng);
    } else {
      // k distinct coordinates by a partial Fisher–Yates shuffle.
      std::iota(coords.begin(), coords.end(), 0);
      for (int i = 0; i < k; ++i) {
        std::uniform_int_distribution<int> pick(i, static_cast<int>(d) - 1);
        std::swap(coords[static_cast<std::size_t>(i)], coords[static_cast<std::size_t>(pick(rng))]);
        w[coords[static_cast<std::size_t>(i)]] = gauss(rng);
      }
    }
    if (w.squaredNorm() == 0.0f) w[0] = 1.0f;  // a Gaussian draw of exact zeros; keep w valid
    add_thresholds(w, options_.thresholds_per_direction);
  }
}

}  // namespace mrf3d

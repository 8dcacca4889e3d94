#include "mrf3d/retrieval/compute_pair_distances.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace mrf3d {

PairDistances compute_pair_distances(const Points3f& points) {
  const Eigen::Index n = points.rows();
  PairDistances out;
  std::vector<std::array<float, 3>> p(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) p[static_cast<std::size_t>(i)] = {points(i, 0), points(i, 1), points(i, 2)};
  std::vector<std::array<float, 3>> distinct = p;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  const auto K = static_cast<Eigen::Index>(distinct.size());
  out.group.resize(static_cast<std::size_t>(n));
  std::vector<double> count(static_cast<std::size_t>(K), 0.0);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto g =
        std::lower_bound(distinct.begin(), distinct.end(), p[static_cast<std::size_t>(i)]) - distinct.begin();
    out.group[static_cast<std::size_t>(i)] = g;
    ++count[static_cast<std::size_t>(g)];
  }
  out.distance = Eigen::MatrixXd::Zero(K, K);
  if (n < 2) return out;
  double sum = 0, sum_sq = 0;  // over unordered pairs of distinct points, each weighted by both counts
  for (Eigen::Index a = 0; a < K; ++a)
    for (Eigen::Index b = a + 1; b < K; ++b) {
      const auto& pa = distinct[static_cast<std::size_t>(a)];
      const auto& pb = distinct[static_cast<std::size_t>(b)];
      const double dx = pa[0] - pb[0], dy = pa[1] - pb[1], dz = pa[2] - pb[2];
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      out.distance(a, b) = out.distance(b, a) = d;
      const double w = count[static_cast<std::size_t>(a)] * count[static_cast<std::size_t>(b)];
      sum += w * d;
      sum_sq += w * d * d;
    }
  const double pairs = static_cast<double>(n) * static_cast<double>(n - 1) / 2;
  out.mean = sum / pairs;
  out.variance = sum_sq / pairs - out.mean * out.mean;
  return out;
}

}  // namespace mrf3d

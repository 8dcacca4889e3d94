#include "mrf3d/retrieval/relative_edge_weights.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace mrf3d {

double mean_pair_distance(const Points3f& matched) {
  const Eigen::Index n = matched.rows();
  if (n < 2) return 0;
  std::vector<std::array<float, 3>> p(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) p[static_cast<std::size_t>(i)] = {matched(i, 0), matched(i, 1), matched(i, 2)};
  std::sort(p.begin(), p.end());
  std::vector<std::array<float, 3>> point;  // distinct points and how often each occurs
  std::vector<double> count;
  for (const auto& q : p) {
    if (point.empty() || q != point.back()) {
      point.push_back(q);
      count.push_back(0);
    }
    ++count.back();
  }
  double sum = 0;  // over unordered pairs of distinct points, each weighted by both counts
  for (std::size_t a = 0; a < point.size(); ++a)
    for (std::size_t b = a + 1; b < point.size(); ++b) {
      const double dx = point[a][0] - point[b][0], dy = point[a][1] - point[b][1], dz = point[a][2] - point[b][2];
      sum += count[a] * count[b] * std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  return 2 * sum / (static_cast<double>(n) * static_cast<double>(n - 1));
}

std::vector<float> scaled_edge_lengths(const Points3f& matched, std::span<const GraphEdge> edges, float scale) {
  std::vector<float> w(edges.size());
  for (std::size_t e = 0; e < edges.size(); ++e)
    w[e] = (matched.row(edges[e][0]) - matched.row(edges[e][1])).norm() * scale;
  return w;
}

std::vector<float> relative_edge_weights(const Points3f& matched, std::span<const GraphEdge> edges, double chance,
                                         double rho) {
  if (!(chance > 0)) return std::vector<float>(edges.size(), static_cast<float>(rho));
  return scaled_edge_lengths(matched, edges, static_cast<float>(rho / chance));
}

}  // namespace mrf3d

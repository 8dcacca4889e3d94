#include "mrf3d/retrieval/relative_edge_weights.h"

#include "mrf3d/retrieval/compute_pair_distances.h"

namespace mrf3d {

double mean_pair_distance(const Points3f& matched) {
  return matched.rows() < 2 ? 0.0 : compute_pair_distances(matched).mean;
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

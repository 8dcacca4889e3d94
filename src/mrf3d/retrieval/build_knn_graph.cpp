#include "mrf3d/retrieval/build_knn_graph.h"

#include <algorithm>
#include <string>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

std::vector<GraphEdge> build_knn_graph(const Points3f& positions, int k) {
  if (k < 1) throw Error("build_knn_graph: k must be >= 1, got " + std::to_string(k));
  const int n = static_cast<int>(positions.rows());
  std::vector<GraphEdge> edges;
  if (n < 2) return edges;
  const KdTree3f tree(positions);
  const int kk = std::min(k + 1, n);  // the point itself comes back first
  std::vector<int> idx(static_cast<std::size_t>(kk));
  std::vector<float> d2(static_cast<std::size_t>(kk));
  edges.reserve(static_cast<std::size_t>(n) * static_cast<std::size_t>(k));
  for (int i = 0; i < n; ++i) {
    const int found = tree.knn(positions.row(i).transpose(), kk, idx.data(), d2.data());
    for (int m = 0; m < found; ++m)
      if (idx[static_cast<std::size_t>(m)] != i)
        edges.push_back({std::min(i, idx[static_cast<std::size_t>(m)]), std::max(i, idx[static_cast<std::size_t>(m)])});
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  return edges;
}

}  // namespace mrf3d

#pragma once
// The query's neighbourhood graph of the RTF model (seed §2.3.1): keypoints joined to their k nearest keypoints,
// symmetrised (an edge when either end is among the other's k nearest), each undirected edge once.
#include <vector>

#include "mrf3d/core/solve_quadratic_mrf.h"
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

// Inputs: positions (n × 3 keypoints, finite), k (neighbours per point, >= 1; fewer when n <= k).
// Output: edges (i, j) with i < j, sorted, no duplicates; empty when n < 2.
// Throws mrf3d::Error on k < 1 or a non-finite coordinate.
std::vector<GraphEdge> build_knn_graph(const Points3f& positions, int k);

}  // namespace mrf3d

// The query's neighbourhood graph of the RTF model: the symmetric kNN graph.
#include <gtest/gtest.h>

#include "mrf3d/retrieval/build_knn_graph.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

TEST(BuildKnnGraph, SymmetricNearestNeighbours) {
  // Points on a line at 0, 1, 2, 10, 11: with k = 1, edges 0-1, 1-2 (2's nearest is 1), 3-4.
  Points3f p(5, 3);
  p.setZero();
  p(1, 0) = 1;
  p(2, 0) = 2;
  p(3, 0) = 10;
  p(4, 0) = 11;
  const auto e = build_knn_graph(p, 1);
  const std::vector<GraphEdge> expected{{0, 1}, {1, 2}, {3, 4}};
  EXPECT_EQ(e, expected);
  EXPECT_EQ(build_knn_graph(p, 10).size(), 10u);  // complete graph on 5 points
  EXPECT_TRUE(build_knn_graph(p.topRows(1), 3).empty());
  EXPECT_THROW(build_knn_graph(p, 0), Error);
}

}  // namespace
}  // namespace mrf3d

// The pairwise term against the query's own chance level: the weights do not depend on the model's size or
// placement, a collapsed match gets the chance weight, and the chance level is the mean over all pairs.
#include <gtest/gtest.h>

#include <random>

#include "mrf3d/retrieval/relative_edge_weights.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

TEST(MeanPairDistance, EqualsTheBruteForceMeanOverAllPairs) {
  // Points drawn from a few voxel centres (repeats, as the voxel forests give) and from anywhere.
  Rng rng(9);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::uniform_int_distribution<int> centre(0, 4);
  Points3f centres(5, 3);
  for (Eigen::Index i = 0; i < 5; ++i)
    for (int a = 0; a < 3; ++a) centres(i, a) = u(rng);
  for (const bool repeats : {true, false}) {
    Points3f v(41, 3);
    for (Eigen::Index i = 0; i < v.rows(); ++i)
      if (repeats)
        v.row(i) = centres.row(centre(rng));
      else
        for (int a = 0; a < 3; ++a) v(i, a) = u(rng);
    double sum = 0;
    for (Eigen::Index i = 0; i < v.rows(); ++i)
      for (Eigen::Index j = 0; j < v.rows(); ++j)
        if (i != j) sum += (v.row(i) - v.row(j)).cast<double>().norm();
    EXPECT_NEAR(mean_pair_distance(v), sum / (41.0 * 40.0), 1e-9) << (repeats ? "repeats" : "distinct");
  }
  EXPECT_EQ(mean_pair_distance(Points3f(1, 3)), 0.0);
  EXPECT_EQ(mean_pair_distance(Points3f(0, 3)), 0.0);
}

TEST(RelativeEdgeWeights, IndependentOfTheModelsScaleAndPlacement) {
  Rng rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Points3f v(30, 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int a = 0; a < 3; ++a) v(i, a) = u(rng);
  const std::vector<GraphEdge> edges{{0, 1}, {1, 2}, {5, 9}, {29, 3}};
  const double c = mean_pair_distance(v);
  ASSERT_GT(c, 0);
  const auto w = relative_edge_weights(v, edges, c, 0.3);
  for (std::size_t e = 0; e < edges.size(); ++e)
    EXPECT_NEAR(w[e], (v.row(edges[e][0]) - v.row(edges[e][1])).norm() / c * 0.3, 1e-6);
  // The same matches in a model 7.5 times larger and moved: the same weights.
  Points3f big = (7.5f * v).rowwise() + Eigen::RowVector3f(10, -4, 2);
  const auto wb = relative_edge_weights(big, edges, mean_pair_distance(big), 0.3);
  for (std::size_t e = 0; e < edges.size(); ++e) EXPECT_NEAR(wb[e], w[e], 1e-5 * (1 + w[e]));
}

TEST(RelativeEdgeWeights, ACollapsedMatchGetsTheChanceWeight) {
  // Every query patch matched to the same voxel centre: zero-length edges, which a fixed per-model scale would
  // count as perfectly consistent; against the query's own chance level they are as good as random.
  Points3f v(10, 3);
  v.rowwise() = Eigen::RowVector3f(0.5f, 0.25f, 1.0f);
  const std::vector<GraphEdge> edges{{0, 1}, {2, 3}, {4, 9}};
  const double c = mean_pair_distance(v);
  EXPECT_EQ(c, 0.0);
  for (const float w : relative_edge_weights(v, edges, c, 0.4)) EXPECT_FLOAT_EQ(w, 0.4f);
}

}  // namespace
}  // namespace mrf3d

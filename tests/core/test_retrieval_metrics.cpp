// Retrieval metrics against hand-computed values on a toy ranking.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "mrf3d/core/retrieval_metrics.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

// Toy ranking of 6 items, R = 3 relevant in the database: ranks 1, 3 and 6 relevant.
const std::vector<std::uint8_t> kToy{1, 0, 1, 0, 0, 1};

TEST(RetrievalMetrics, AveragePrecisionByHand) {
  // AP = (1/1 + 2/3 + 3/6) / 3 = 0.7222…
  EXPECT_NEAR(compute_average_precision(kToy, 3), (1.0 + 2.0 / 3.0 + 0.5) / 3.0, 1e-12);
  // Only two of the relevant items listed (R = 3): (1 + 2/3) / 3.
  EXPECT_NEAR(compute_average_precision(std::vector<std::uint8_t>{1, 0, 1}, 3), (1.0 + 2.0 / 3.0) / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(compute_average_precision(std::vector<std::uint8_t>{1, 1, 0, 0}, 2), 1.0);
  EXPECT_DOUBLE_EQ(compute_average_precision(std::vector<std::uint8_t>{0, 0, 0}, 2), 0.0);
}

TEST(RetrievalMetrics, NdcgBySeedDefinition) {
  // DCG = 1/log2(2) + 1/log2(4) + 1/log2(7) = 1 + 0.5 + 0.356207…; ideal = 1 + 1/log2(3) + 1/log2(4).
  const double dcg = 1.0 + 0.5 + 1.0 / std::log2(7.0);
  const double ideal = 1.0 + 1.0 / std::log2(3.0) + 0.5;
  EXPECT_NEAR(compute_ndcg(kToy, 3), dcg / ideal, 1e-12);
  EXPECT_NEAR(compute_ndcg(kToy, 3), 0.87108, 1e-5);  // 1.856207 / 2.130930
  EXPECT_DOUBLE_EQ(compute_ndcg(std::vector<std::uint8_t>{1, 1, 1, 0}, 3), 1.0);
  // All items relevant: the seed's formula read literally (normaliser over all N) gives 1 too.
  EXPECT_DOUBLE_EQ(compute_ndcg(std::vector<std::uint8_t>{1, 1, 1}, 3), 1.0);
}

TEST(RetrievalMetrics, PrecisionRecallCurve) {
  const auto c = compute_precision_recall(kToy, 3);
  ASSERT_EQ(c.size(), 6u);
  const double recall[] = {1.0 / 3, 1.0 / 3, 2.0 / 3, 2.0 / 3, 2.0 / 3, 1.0};
  const double precision[] = {1.0, 0.5, 2.0 / 3, 0.5, 0.4, 0.5};
  for (int r = 0; r < 6; ++r) {
    EXPECT_NEAR(c[r].recall, recall[r], 1e-12) << r;
    EXPECT_NEAR(c[r].precision, precision[r], 1e-12) << r;
  }
  // Interpolated: P(0) = 1, P(0.5) = max precision at recall >= 0.5 = 2/3, P(1) = 0.5.
  const std::vector<double> levels{0.0, 1.0 / 3, 0.5, 2.0 / 3, 1.0};
  const auto p = interpolate_precision(c, levels);
  EXPECT_NEAR(p[0], 1.0, 1e-12);
  EXPECT_NEAR(p[1], 1.0, 1e-12);
  EXPECT_NEAR(p[2], 2.0 / 3, 1e-12);
  EXPECT_NEAR(p[3], 2.0 / 3, 1e-12);
  EXPECT_NEAR(p[4], 0.5, 1e-12);
  // A level beyond the list's recall: 0.
  EXPECT_EQ(interpolate_precision(compute_precision_recall(std::vector<std::uint8_t>{1, 0}, 2), levels)[4], 0.0);
}

TEST(RetrievalMetrics, RejectsInconsistentCounts) {
  EXPECT_THROW(compute_average_precision(kToy, 0), Error);
  EXPECT_THROW(compute_ndcg(kToy, 2), Error);  // three relevant items listed
  EXPECT_THROW(compute_precision_recall(kToy, -1), Error);
}

}  // namespace
}  // namespace mrf3d

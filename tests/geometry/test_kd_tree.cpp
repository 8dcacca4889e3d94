#include <gtest/gtest.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;

namespace {

Points3f random_points(int n, Rng& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

// (squared distance, index) of every point, sorted.
std::vector<std::pair<float, int>> brute_force(const Points3f& p, const Eigen::Vector3f& q) {
  std::vector<std::pair<float, int>> d(p.rows());
  for (int i = 0; i < p.rows(); ++i) d[i] = {(p.row(i).transpose() - q).squaredNorm(), i};
  std::sort(d.begin(), d.end());
  return d;
}

}  // namespace

TEST(KdTree3f, NearestKnnAndRadiusMatchBruteForce) {
  Rng rng(7);
  const Points3f points = random_points(3000, rng);
  const Points3f queries = random_points(200, rng) * 1.2f;  // some outside the cloud's box
  const KdTree3f tree(points);
  EXPECT_EQ(&tree.points(), &points);
  constexpr int k = 12;
  constexpr float radius = 0.2f;
  for (int qi = 0; qi < queries.rows(); ++qi) {
    const Eigen::Vector3f q = queries.row(qi).transpose();
    const auto truth = brute_force(points, q);

    const auto [index, d2] = tree.nearest(q);
    EXPECT_EQ(index, truth[0].second);
    EXPECT_FLOAT_EQ(d2, truth[0].first);

    int idx[k];
    float dist[k];
    ASSERT_EQ(tree.knn(q, k, idx, dist), k);
    for (int j = 0; j < k; ++j) {
      EXPECT_EQ(idx[j], truth[j].second) << "query " << qi << " rank " << j;
      EXPECT_FLOAT_EQ(dist[j], truth[j].first);
    }

    const auto found = tree.radius_search(q, radius);
    std::size_t expected = 0;
    while (expected < truth.size() && truth[expected].first < radius * radius) ++expected;
    ASSERT_EQ(found.size(), expected) << "query " << qi;
    for (std::size_t j = 0; j < found.size(); ++j) {
      EXPECT_EQ(found[j].first, truth[j].second);
      EXPECT_FLOAT_EQ(found[j].second, truth[j].first);
    }

    // Bounded nearest: the same point when it is within the bound, none otherwise.
    const float bound = std::sqrt(truth[0].first);
    EXPECT_EQ(tree.nearest(q, bound * 1.01f + 1e-6f).first, truth[0].second);
    EXPECT_EQ(tree.nearest(q, bound * 0.99f).first, -1);
  }
}

TEST(KdTree3f, KnnReturnsFewerWhenTreeIsSmall) {
  Points3f p(3, 3);
  p << 0, 0, 0, 1, 0, 0, 0, 2, 0;
  const KdTree3f tree(p);
  int idx[5];
  float d2[5];
  ASSERT_EQ(tree.knn(Eigen::Vector3f(0.1f, 0, 0), 5, idx, d2), 3);
  EXPECT_EQ(idx[0], 0);
  EXPECT_EQ(idx[1], 1);
  EXPECT_EQ(idx[2], 2);
  EXPECT_FLOAT_EQ(d2[2], 0.1f * 0.1f + 4.0f);
  EXPECT_EQ(tree.knn(Eigen::Vector3f::Zero(), 0, idx, d2), 0);
  EXPECT_TRUE(tree.radius_search(Eigen::Vector3f(10, 0, 0), 1.0f).empty());
}

TEST(KdTree3f, ConcurrentQueriesEqualSerialOnes) {
  Rng rng(11);
  const Points3f points = random_points(5000, rng);
  const Points3f queries = random_points(4000, rng);
  const KdTree3f tree(points);
  std::vector<int> serial(queries.rows()), parallel(queries.rows());
  for (int i = 0; i < queries.rows(); ++i) serial[i] = tree.nearest(queries.row(i).transpose()).first;
  tbb::parallel_for(0, static_cast<int>(queries.rows()),
                    [&](int i) { parallel[i] = tree.nearest(queries.row(i).transpose()).first; });
  EXPECT_EQ(serial, parallel);
}

TEST(KdTree3f, RejectsEmptyAndNonFinitePoints) {
  const Points3f empty(0, 3);
  EXPECT_THROW(KdTree3f{empty}, Error);
  Points3f bad = Points3f::Zero(4, 3);
  bad(2, 1) = std::numeric_limits<float>::quiet_NaN();
  try {
    KdTree3f tree(bad);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("point 2"), std::string::npos) << e.what();
  }
}

// Spin-image supports hold thousands of points, sorted by a bucketed counting sort: the order must be the
// (distance, index) order of a full sort, ties (duplicate points) by index.
TEST(KdTree3f, LargeRadiusSearchIsSortedLikeBruteForce) {
  Rng rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Points3f points(6000, 3);
  for (int i = 0; i < 5000; ++i) {
    const float x = u(rng), y = u(rng);
    points.row(i) << x, y, 0.2f * x * y;  // a curved surface patch
  }
  for (int i = 5000; i < 6000; ++i) points.row(i) = points.row(i - 5000 + (i % 7));  // duplicates: exact ties
  const KdTree3f tree(points);
  for (int qi = 0; qi < 20; ++qi) {
    const Eigen::Vector3f q = points.row(qi * 37).transpose();
    for (const float radius : {0.3f, 0.9f}) {
      const auto truth = brute_force(points, q);
      const auto found = tree.radius_search(q, radius);
      std::size_t expected = 0;
      while (expected < truth.size() && truth[expected].first < radius * radius) ++expected;
      ASSERT_GE(expected, 64u);  // the counting-sort path (64 and more)
      ASSERT_EQ(found.size(), expected) << "query " << qi;
      for (std::size_t j = 0; j < found.size(); ++j) {
        ASSERT_EQ(found[j].first, truth[j].second) << "query " << qi << " rank " << j;
        ASSERT_FLOAT_EQ(found[j].second, truth[j].first);
      }
    }
  }
}

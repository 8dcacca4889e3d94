// The ranking SVM: learns a planted ranking from pairwise preferences, keeps uniform weights when told to and the
// data say little, skips empty preferences and rejects bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "mrf3d/core/train_rank_svm.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

using SparseRows = Eigen::SparseMatrix<double, Eigen::RowMajor>;

// Items with random features; every preference says "a ranks above b" under the planted weights w_true, given as
// d = x_a − x_b (so wᵀd > 0 is wanted).
struct Preferences {
  SparseRows differences;
  std::vector<Eigen::VectorXd> held_out;  // further differences with the same planted order
};

Preferences planted(const Eigen::VectorXd& w_true, int pairs, int held_out, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto D = w_true.size();
  auto difference = [&] {
    Eigen::VectorXd a(D), b(D);
    for (Eigen::Index j = 0; j < D; ++j) {
      a[j] = u(rng);
      b[j] = u(rng);
    }
    return (w_true.dot(a - b) >= 0 ? a - b : b - a).eval();
  };
  Preferences p;
  std::vector<Eigen::Triplet<double>> t;
  for (int r = 0; r < pairs; ++r) {
    const Eigen::VectorXd d = difference();
    for (Eigen::Index j = 0; j < D; ++j) t.emplace_back(r, j, d[j]);
  }
  p.differences.resize(pairs, D);
  p.differences.setFromTriplets(t.begin(), t.end());
  for (int r = 0; r < held_out; ++r) p.held_out.push_back(difference());
  return p;
}

double agreement(const std::vector<double>& w, const std::vector<Eigen::VectorXd>& ds) {
  const Eigen::Map<const Eigen::VectorXd> wv(w.data(), static_cast<Eigen::Index>(w.size()));
  int ok = 0;
  for (const auto& d : ds) ok += wv.dot(d) > 0;
  return static_cast<double>(ok) / static_cast<double>(ds.size());
}

TEST(TrainRankSvm, LearnsAPlantedRankingThatGeneralises) {
  Eigen::VectorXd w_true(6);
  w_true << 3, 0.8, 1.5, 0, 2, 0.5;
  const Preferences p = planted(w_true, 400, 2000, 11);
  for (const double scale : {0.0, 100.0}) {
    RankSvmOptions o;
    o.C = 10;
    o.uniform_scale = scale;
    const RankSvmModel m = train_rank_svm(p.differences, o);
    ASSERT_EQ(m.w.size(), 6u);
    EXPECT_EQ(m.pairs, 400);
    EXPECT_GT(agreement(m.w, p.held_out), 0.95) << "uniform_scale " << scale;
    // Unit weights order these preferences clearly worse: the SVM learned the planted weights' shape.
    EXPECT_LT(agreement(std::vector<double>(6, 1.0), p.held_out), 0.9);
    // The heaviest planted feature gets the largest weight, the zero one the smallest.
    EXPECT_EQ(std::max_element(m.w.begin(), m.w.end()) - m.w.begin(), 0);
    EXPECT_EQ(std::min_element(m.w.begin(), m.w.end()) - m.w.begin(), 3);
  }
}

TEST(TrainRankSvm, TowardsUniformKeepsUniformWeightsAtSmallC) {
  // Few noisy preferences and a tiny C: with the towards-uniform feature the weights stay (nearly) equal and
  // positive; with the plain regulariser they shrink towards 0.
  Eigen::VectorXd w_true(5);
  w_true << 1, 1.2, 0.8, 1, 1.1;
  const Preferences p = planted(w_true, 20, 1, 5);
  RankSvmOptions o;
  o.C = 1e-6;
  o.uniform_scale = 100;
  const RankSvmModel uniform = train_rank_svm(p.differences, o);
  const double mean = std::accumulate(uniform.w.begin(), uniform.w.end(), 0.0) / 5;
  EXPECT_GT(mean, 0.1);
  for (const double v : uniform.w) EXPECT_NEAR(v, mean, 0.02 * mean);
  o.uniform_scale = 0;
  const RankSvmModel plain = train_rank_svm(p.differences, o);
  for (const double v : plain.w) EXPECT_LT(std::abs(v), 0.01 * mean);
}

TEST(TrainRankSvm, SkipsEmptyPreferencesAndRejectsBadInput) {
  std::vector<Eigen::Triplet<double>> t{{0, 0, 1.0}, {0, 1, -0.5}, {2, 1, 2.0}};  // row 1 says nothing
  SparseRows d(3, 2);
  d.setFromTriplets(t.begin(), t.end());
  EXPECT_EQ(train_rank_svm(d).pairs, 2);
  SparseRows empty(2, 2);
  EXPECT_THROW(train_rank_svm(empty), Error);
  EXPECT_THROW(train_rank_svm(SparseRows(0, 0)), Error);
  RankSvmOptions bad;
  bad.C = 0;
  EXPECT_THROW(train_rank_svm(d, bad), Error);
  bad = {};
  bad.eps = -1;
  EXPECT_THROW(train_rank_svm(d, bad), Error);
  bad = {};
  bad.uniform_scale = -1;
  EXPECT_THROW(train_rank_svm(d, bad), Error);
}

}  // namespace
}  // namespace mrf3d

// The quadratic MRF solve (the RTF inference): conjugate gradient equals a dense solve.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <limits>
#include <random>

#include "mrf3d/core/solve_quadratic_mrf.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

TEST(SolveQuadraticMrf, EqualsDenseSolve) {
  Rng rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int n = 40;
  // A ring plus random chords, one repeated edge (its weights add up).
  std::vector<GraphEdge> edges;
  for (int i = 0; i < n; ++i) edges.push_back({i, (i + 1) % n});
  std::uniform_int_distribution<int> node(0, n - 1);
  while (edges.size() < 3 * n) {
    const int i = node(rng), j = node(rng);
    if (i != j) edges.push_back({i, j});
  }
  edges.push_back(edges[5]);
  std::vector<float> w(edges.size()), mu(n);
  for (auto& x : w) x = 0.2f * u(rng);  // small enough that H stays positive definite at every λ below
  for (auto& x : mu) x = u(rng);
  for (double lambda : {0.9, 0.7, 0.5}) {
    QuadraticMrfOptions o;
    o.lambda = lambda;
    o.tolerance = 1e-12;
    const QuadraticMrfSolution r = solve_quadratic_mrf(mu, edges, w, o);
    Eigen::MatrixXd H = lambda * Eigen::MatrixXd::Identity(n, n);
    for (std::size_t e = 0; e < edges.size(); ++e) {
      H(edges[e][0], edges[e][1]) += (1 - lambda) * w[e];
      H(edges[e][1], edges[e][0]) += (1 - lambda) * w[e];
    }
    const Eigen::VectorXd c = lambda * Eigen::Map<Eigen::VectorXf>(mu.data(), n).cast<double>();
    const Eigen::VectorXd dense = H.partialPivLu().solve(c);
    EXPECT_LT((r.y - dense).norm(), 1e-8 * dense.norm()) << "lambda " << lambda;
    EXPECT_NEAR(r.score, dense.sum(), 1e-8 * std::abs(dense.sum()));
    EXPECT_GT(r.iterations, 0);
  }
  // λ = 1: y = μ.
  QuadraticMrfOptions one;
  one.lambda = 1.0;
  const auto r1 = solve_quadratic_mrf(mu, edges, w, one);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(r1.y[i], mu[static_cast<std::size_t>(i)], 1e-7);
}

TEST(SolveQuadraticMrf, LargerDistancesLowerTheScore) {
  // Same unary, one graph with short matched distances, one with long: the consistent one scores higher.
  const std::vector<GraphEdge> edges{{0, 1}, {1, 2}, {2, 3}};
  const std::vector<float> mu{0.5f, 0.4f, 0.6f, 0.5f};
  const std::vector<float> near{0.01f, 0.02f, 0.01f}, far{0.8f, 0.9f, 0.7f};
  EXPECT_GT(solve_quadratic_mrf(mu, edges, near).score, solve_quadratic_mrf(mu, edges, far).score);
}

TEST(SolveQuadraticMrf, RejectsBadInput) {
  const std::vector<float> mu{1.0f, 1.0f};
  const std::vector<GraphEdge> self{{0, 0}}, out{{0, 5}}, ok{{0, 1}};
  const std::vector<float> one{1.0f}, negative{-1.0f};
  EXPECT_THROW(solve_quadratic_mrf(mu, self, one), Error);
  EXPECT_THROW(solve_quadratic_mrf(mu, out, one), Error);
  EXPECT_THROW(solve_quadratic_mrf(mu, ok, negative), Error);
  EXPECT_THROW(solve_quadratic_mrf(mu, ok, std::vector<float>{}), Error);
  QuadraticMrfOptions bad;
  bad.lambda = 0.0;
  EXPECT_THROW(solve_quadratic_mrf(mu, ok, one, bad), Error);
}

TEST(SolveQuadraticMrf, DenseWeightsWithNegativeEntriesEqualADenseSolve) {
  Rng rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 30;
  Eigen::MatrixXd W(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j <= i; ++j) W(i, j) = W(j, i) = (i == j ? 5.0 : 0.1 * u(rng));  // the diagonal is ignored
  std::vector<float> mu(n);
  for (auto& x : mu) x = static_cast<float>(u(rng) + 1.5);
  for (double lambda : {0.9, 0.6}) {
    QuadraticMrfOptions o;
    o.lambda = lambda;
    o.tolerance = 1e-12;
    const QuadraticMrfSolution r = solve_quadratic_mrf(mu, W, o);
    Eigen::MatrixXd H = (1 - lambda) * W;
    H.diagonal().setConstant(lambda);
    const Eigen::VectorXd c = lambda * Eigen::Map<Eigen::VectorXf>(mu.data(), n).cast<double>();
    const Eigen::VectorXd dense = H.partialPivLu().solve(c);
    EXPECT_LT((r.y - dense).norm(), 1e-8 * dense.norm()) << "lambda " << lambda;
    EXPECT_NEAR(r.score, dense.sum(), 1e-8 * std::abs(dense.sum()));
  }
  // Non-negative weights: the dense form gives the sparse form's answer on the same graph.
  const std::vector<GraphEdge> edges{{0, 1}, {1, 2}, {2, 3}, {0, 3}};
  const std::vector<float> w{0.3f, 0.1f, 0.7f, 0.2f}, mu4{0.5f, 0.4f, 0.6f, 0.5f};
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(4, 4);
  for (std::size_t e = 0; e < edges.size(); ++e) D(edges[e][0], edges[e][1]) = D(edges[e][1], edges[e][0]) = w[e];
  QuadraticMrfOptions tight;
  tight.tolerance = 1e-12;
  EXPECT_NEAR(solve_quadratic_mrf(mu4, D, tight).score, solve_quadratic_mrf(mu4, edges, w, tight).score, 1e-6);
  // λ = 1: y = μ; bad input is refused.
  QuadraticMrfOptions one;
  one.lambda = 1.0;
  const auto r1 = solve_quadratic_mrf(mu4, D, one);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(r1.y[i], mu4[static_cast<std::size_t>(i)], 1e-7);
  EXPECT_THROW(solve_quadratic_mrf(mu4, Eigen::MatrixXd::Zero(3, 3)), Error);
  Eigen::MatrixXd nan = D;
  nan(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(solve_quadratic_mrf(mu4, nan), Error);
}

}  // namespace
}  // namespace mrf3d

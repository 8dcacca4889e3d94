// The quadratic MRF solve (the RTF inference): conjugate gradient equals a dense solve.
#include <gtest/gtest.h>

#include <Eigen/Dense>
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

}  // namespace
}  // namespace mrf3d

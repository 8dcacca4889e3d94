// The RTF inference: conjugate gradient equals a dense solve; the query graph is the symmetric kNN graph.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "mrf3d/retrieval/build_knn_graph.h"
#include "mrf3d/retrieval/solve_rtf_inference.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

TEST(SolveRtfInference, EqualsDenseSolve) {
  Rng rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int n = 40;
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) p(i, a) = u(rng);
  const auto edges = build_knn_graph(p, 6);
  std::vector<float> w(edges.size()), mu(n);
  for (auto& x : w) x = u(rng);
  for (auto& x : mu) x = u(rng);
  for (double lambda : {0.9, 0.7, 0.5}) {
    RtfInferenceOptions o;
    o.lambda = lambda;
    o.tolerance = 1e-12;
    const RtfInferenceResult r = solve_rtf_inference(mu, edges, w, o);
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
  RtfInferenceOptions one;
  one.lambda = 1.0;
  const auto r1 = solve_rtf_inference(mu, edges, w, one);
  for (int i = 0; i < n; ++i) EXPECT_NEAR(r1.y[i], mu[static_cast<std::size_t>(i)], 1e-7);
}

TEST(SolveRtfInference, LargerDistancesLowerTheScore) {
  // Same unary, one graph with short matched distances, one with long: the consistent one scores higher.
  const std::vector<GraphEdge> edges{{0, 1}, {1, 2}, {2, 3}};
  const std::vector<float> mu{0.5f, 0.4f, 0.6f, 0.5f};
  const std::vector<float> near{0.01f, 0.02f, 0.01f}, far{0.8f, 0.9f, 0.7f};
  EXPECT_GT(solve_rtf_inference(mu, edges, near).score, solve_rtf_inference(mu, edges, far).score);
}

TEST(SolveRtfInference, RejectsBadInput) {
  const std::vector<float> mu{1.0f, 1.0f};
  const std::vector<GraphEdge> self{{0, 0}}, out{{0, 5}}, ok{{0, 1}};
  const std::vector<float> one{1.0f}, negative{-1.0f};
  EXPECT_THROW(solve_rtf_inference(mu, self, one), Error);
  EXPECT_THROW(solve_rtf_inference(mu, out, one), Error);
  EXPECT_THROW(solve_rtf_inference(mu, ok, negative), Error);
  EXPECT_THROW(solve_rtf_inference(mu, ok, std::vector<float>{}), Error);
  RtfInferenceOptions bad;
  bad.lambda = 0.0;
  EXPECT_THROW(solve_rtf_inference(mu, ok, one, bad), Error);
}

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

#include "mrf3d/core/solve_quadratic_mrf.h"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
// CG on H y = c (H symmetric, both triangles stored) with the options' stopping rule.
template <class Solver, class Matrix>
QuadraticMrfSolution solve_by_cg(const Matrix& H, const Eigen::VectorXd& c, const QuadraticMrfOptions& options) {
  Solver cg;
  cg.setTolerance(options.tolerance);
  cg.setMaxIterations(options.max_iterations);
  cg.compute(H);
  QuadraticMrfSolution result;
  result.y = cg.solve(c);
  result.iterations = static_cast<int>(cg.iterations());
  result.error = cg.error();
  result.score = result.y.sum();
  return result;
}
}  // namespace

QuadraticMrfSolution solve_quadratic_mrf(std::span<const float> mu, std::span<const GraphEdge> edges,
                                         std::span<const float> weights, const QuadraticMrfOptions& options) {
  if (!(options.lambda > 0.0 && options.lambda <= 1.0))
    throw Error("solve_quadratic_mrf: lambda must be in (0, 1], got " + std::to_string(options.lambda));
  if (weights.size() != edges.size())
    throw Error("solve_quadratic_mrf: " + std::to_string(weights.size()) + " weights for " +
                std::to_string(edges.size()) + " edges");
  const auto n = static_cast<Eigen::Index>(mu.size());
  QuadraticMrfSolution result;
  const Eigen::VectorXd c = options.lambda * Eigen::Map<const Eigen::VectorXf>(mu.data(), n).cast<double>();
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<std::size_t>(n) + 2 * edges.size());
  for (Eigen::Index i = 0; i < n; ++i) triplets.emplace_back(i, i, options.lambda);
  const double pair = 1.0 - options.lambda;
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const auto [i, j] = edges[e];
    if (i < 0 || j < 0 || i >= n || j >= n || i == j)
      throw Error("solve_quadratic_mrf: edge " + std::to_string(e) + " (" + std::to_string(i) + ", " +
                  std::to_string(j) + ") is out of range or a self loop");
    if (!(weights[e] >= 0.0f) || !std::isfinite(weights[e]))
      throw Error("solve_quadratic_mrf: weight of edge " + std::to_string(e) + " is negative or not finite");
    if (pair == 0.0 || weights[e] == 0.0f) continue;
    triplets.emplace_back(i, j, pair * weights[e]);
    triplets.emplace_back(j, i, pair * weights[e]);
  }
  if (pair == 0.0 || n == 0) {  // H = λI: y = μ exactly
    result.y = c / options.lambda;
    result.score = result.y.sum();
    return result;
  }
  Eigen::SparseMatrix<double> H(n, n);
  H.setFromTriplets(triplets.begin(), triplets.end());  // duplicate edges add up
  return solve_by_cg<Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper>>(H, c, options);
}

QuadraticMrfSolution solve_quadratic_mrf(std::span<const float> mu, Eigen::MatrixXd weights,
                                         const QuadraticMrfOptions& options) {
  if (!(options.lambda > 0.0 && options.lambda <= 1.0))
    throw Error("solve_quadratic_mrf: lambda must be in (0, 1], got " + std::to_string(options.lambda));
  const auto n = static_cast<Eigen::Index>(mu.size());
  if (weights.rows() != n || weights.cols() != n)
    throw Error("solve_quadratic_mrf: a " + std::to_string(weights.rows()) + " x " + std::to_string(weights.cols()) +
                " weight matrix for " + std::to_string(n) + " nodes");
  if (!weights.allFinite()) throw Error("solve_quadratic_mrf: the weight matrix has a non-finite entry");
  QuadraticMrfSolution result;
  const Eigen::VectorXd c = options.lambda * Eigen::Map<const Eigen::VectorXf>(mu.data(), n).cast<double>();
  const double pair = 1.0 - options.lambda;
  if (pair == 0.0 || n == 0) {  // H = λI: y = μ exactly
    result.y = c / options.lambda;
    result.score = result.y.sum();
    return result;
  }
  Eigen::MatrixXd& H = weights;  // taken by value: H is built in its place (move the weights in to avoid a copy)
  H *= pair;
  H.diagonal().setConstant(options.lambda);
  // H's diagonal is the constant λ, so a diagonal preconditioner would change nothing.
  return solve_by_cg<
      Eigen::ConjugateGradient<Eigen::MatrixXd, Eigen::Lower | Eigen::Upper, Eigen::IdentityPreconditioner>>(H, c,
                                                                                                             options);
}

}  // namespace mrf3d

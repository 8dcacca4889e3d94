#pragma once
// Inference of a Gaussian (quadratic) MRF over a weighted graph: the stationary point of
//     Ψ(y) = ½ yᵀ H y − cᵀ y,   H = λ I + (1 − λ) W,   c = λ μ,
// i.e. the solution of (λ I + (1 − λ) W) y = λ μ, by conjugate gradient on a sparse matrix (Eigen). W is the
// symmetric matrix of the graph's edge weights (W_ij = W_ji = w_ij per edge, zero diagonal).
//
// This is the seed's RTF inference (§2.5.3, eq. 2.8–2.10): there the pairwise term (eq. 2.7) couples (y_i)_n only
// with (y_j)_n of the same database model n, so every block V_ij of the seed's blockwise V is diagonal and
// H = λI + (1 − λ)V splits into one |V| × |V| system per model, with w_ij the distance of the two matched points
// in that model (retrieval/rtf_index). The system is symmetric, and positive definite when
// λ > (1 − λ) · max_i Σ_j w_ij (Gershgorin) — always the case for λ = 0.9 with weights in units of the model's
// bounding-box diagonal and fewer than 9 neighbours' worth of row weight; elsewhere CG stops at its iteration cap
// and `error` says how far it got (the seed, too, takes the stationary point of a possibly non-convex Ψ).
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>

namespace mrf3d {

// An undirected graph edge (i, j), each edge once (i < j not required).
using GraphEdge = std::array<std::int32_t, 2>;

struct QuadraticMrfOptions {
  double lambda = 0.9;       // weight λ of the unary term, in (0, 1]; 1 gives y = μ
  double tolerance = 1e-6;   // CG relative residual ‖Hy − c‖ / ‖c‖
  int max_iterations = 200;  // CG iterations at most
};

struct QuadraticMrfSolution {
  Eigen::VectorXd y;   // the solution (one value per node)
  double score = 0;    // Σ_i y_i (the RTF model score sₙ)
  int iterations = 0;  // CG iterations used
  double error = 0;    // CG's final relative residual
};

// Solves (λ I + (1 − λ) W) y = λ μ by conjugate gradient.
// Inputs:
//   mu       unary values of the graph's nodes (its size is the node count)
//   edges    undirected edges (node ids in [0, |mu|), no self loops; a repeated edge adds its weights)
//   weights  one non-negative, finite weight per edge
//   options  λ and the CG stopping rule
// Throws mrf3d::Error on λ outside (0, 1], mismatched sizes, a node id out of range, a self loop or a negative or
// non-finite weight.
QuadraticMrfSolution solve_quadratic_mrf(std::span<const float> mu, std::span<const GraphEdge> edges,
                                         std::span<const float> weights, const QuadraticMrfOptions& options = {});

// The same system over a complete graph, W given densely: (λ I + (1 − λ) W) y = λ μ by conjugate gradient.
// Weights may be negative here (a pairwise term that rewards as well as penalises); H then need not be positive
// definite, and `error` says how far CG got within its iteration cap.
// Inputs:
//   mu       unary values of the nodes (|mu| = n)
//   weights  n × n symmetric edge weights, finite (the diagonal is ignored); moved in, H is built in its place
//   options  λ and the CG stopping rule
// Throws mrf3d::Error on λ outside (0, 1], a non-square or mismatched matrix, or a non-finite weight.
QuadraticMrfSolution solve_quadratic_mrf(std::span<const float> mu, Eigen::MatrixXd weights,
                                         const QuadraticMrfOptions& options = {});

}  // namespace mrf3d

#pragma once
// MRF inference of the RTF retrieval model for one database model n (seed §2.5.3, eq. 2.8–2.10).
//
// The pairwise term (eq. 2.7) couples (y_i)_n only with (y_j)_n of the same model n, so every block V_ij of the
// seed's blockwise matrix V is diagonal, diag_n(‖v_iⁿ − v_jⁿ‖), and H = λI + (1 − λ)V splits into N independent
// |V| × |V| systems, one per database model:
//     (λ I + (1 − λ) Dⁿ) yⁿ = λ μⁿ,      Dⁿ_ij = Dⁿ_ji = wⁿ_ij  for every edge (i, j) of the query graph,
// with μⁿ the model's column of the unary scores and wⁿ_ij the distance of the two matched points. The score of the
// model is sₙ = Σ_i yⁿ_i. The system is solved by conjugate gradient on a sparse matrix (Eigen); it is symmetric,
// and positive definite when λ > (1 − λ) · max_i Σ_j wⁿ_ij (Gershgorin) — always the case for λ = 0.9 with
// weights in units of the model's bounding-box diagonal and fewer than 9 neighbours' worth of row weight.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>

namespace mrf3d {

// A query-graph edge (i < j not required; each undirected edge once).
using GraphEdge = std::array<std::int32_t, 2>;

struct RtfInferenceOptions {
  double lambda = 0.9;       // weight λ of the unary term, in (0, 1]; 1 gives y = μ
  double tolerance = 1e-6;   // CG relative residual ‖Hy − c‖ / ‖c‖
  int max_iterations = 200;  // CG iterations at most
};

struct RtfInferenceResult {
  Eigen::VectorXd y;   // the solution yⁿ (|V| values)
  double score = 0;    // sₙ = Σ_i yⁿ_i
  int iterations = 0;  // CG iterations used
  double error = 0;    // CG's final relative residual
};

// Solves (λ I + (1 − λ) D) y = λ μ by conjugate gradient.
// Inputs:
//   mu       unary scores of the |V| query nodes for this model
//   edges    undirected edges of the query graph (node ids in [0, |V|), no self loops)
//   weights  one non-negative weight per edge (the matched points' distance)
//   options  λ and the CG stopping rule
// Throws mrf3d::Error on λ outside (0, 1], mismatched sizes, a node id out of range, a self loop or a negative or
// non-finite weight.
RtfInferenceResult solve_rtf_inference(std::span<const float> mu, std::span<const GraphEdge> edges,
                                       std::span<const float> weights, const RtfInferenceOptions& options = {});

}  // namespace mrf3d

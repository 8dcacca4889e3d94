#pragma once
// The two half-quadratic-splitting steps of EPLL (Zoran & Weiss 2011; seed eqs. 5.5–5.9, 5.16, 5.17 with A = I),
// exposed so that exact EPLL (epll_denoise.h) and the indexed variant share them and tests can check each step.
//
// Image convention: grey Eigen::MatrixXf (rows = y). Patches: every position where a whole p×p patch fits, origin
// (y0, x0), patch index x0·(H − p + 1) + y0; inside a patch, column-major (dx·p + dy) as the GMM.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/make_patch_grid.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"

namespace mrf3d {

// Per-β factors of every component k, with s = 1/β and Σ_k = U diag(λ) Uᵀ:
//   whiten_k = diag((λ + s)^(-1/2)) Uᵀ     so that ‖whiten_k x‖² = xᵀ(Σ_k + sI)⁻¹x
//   log_norm_k = log π_k − ½ Σ log(λ + s)  (the constant −(d/2) log 2π dropped: same for every k)
//   wiener_k = U diag(λ / (λ + s)) Uᵀ = Σ_k (Σ_k + sI)⁻¹
struct EpllStage {
  double beta = 0;                      // β of this stage
  int patch_size = 0;                   // p, with p² = d
  std::vector<Eigen::MatrixXf> whiten;  // K d×d matrices
  std::vector<Eigen::MatrixXf> wiener;  // K d×d matrices
  Eigen::VectorXf log_norm;             // K constants
  // With the Wiener filters, on a CPU with AVX2 + FMA: the same scores at rank d (no flat tail: the exact score up
  // to float rounding) laid out for the indexed rescoring's AVX2 kernel, which the exact selection of epll_z_step
  // then uses, so that exact EPLL runs on the indexed method's own kernel (issue 3: the speed-up must measure the
  // algorithm). Empty otherwise (Eigen's GEMMs score).
  EpllFlatTailStage scan;
};

// Precomputes the factors for one β (parallel over components). with_wiener = false leaves `wiener` empty (for a
// caller that only scores components, e.g. the indexed shortlist, whose Wiener filters come from a WienerBank).
// Throws mrf3d::Error if β ≤ 0 or the mixture's dimension is not a perfect square.
EpllStage prepare_epll_stage(const GaussianMixture& gmm, double beta, bool with_wiener = true);

// z-step for every overlapping patch of x, summed back into image space.
//
// For patch i with mean m_i and DC-removed content c_i = P_i x − m_i 1:
//   k*_i = argmax_k π_k N(c_i; 0, Σ_k + I/β)       (eq. 5.9, all K components, brute force; ties → lowest k)
//   z_i = m_i 1 + Σ_k* (Σ_k* + I/β)⁻¹ c_i           (eq. 5.16 with μ = 0, DC put back)
// and patch_sum = Σ_i P_iᵀ z_i. Work runs in parallel over bands of p patch columns, bands two apart at once, each
// band summed in a fixed order: the result does not depend on the thread count.
//
// Inputs:
//   x           current image, at least p×p, finite
//   stage       prepare_epll_stage for the current β
//   given       optional: one component per patch (size = patch count), used instead of the argmax (for an
//               indexed approximation of eq. 5.9); nullptr = exact selection
// Outputs:
//   patch_sum   same size as x
//   chosen      optional: receives k*_i per patch (patch index order above)
// Throws mrf3d::Error on a size mismatch or a given component out of range.
void epll_z_step(const Eigen::MatrixXf& x, const EpllStage& stage, Eigen::MatrixXf& patch_sum,
                 const std::vector<std::int32_t>* given = nullptr, std::vector<std::int32_t>* chosen = nullptr);

// x-step for denoising (A = I). exact_count = true: the exact minimiser of  λ/2 ‖y − x‖² + β/2 Σ_i ‖P_i x − z_i‖²,
//   x_j = (λ y_j + β patch_sum_j) / (λ + β c_j),
// c_j = number of patches covering pixel j (fewer near the border). exact_count = false: Zoran & Weiss's published
// step (EPLLhalfQuadraticSplit.m), the patch average weighed as if p² patches covered every pixel,
//   x_j = (λ y_j + β p² · patch_sum_j / c_j) / (λ + β p²),
// equal in the interior; near the border the exact minimiser trusts the noisy pixel far more (a corner pixel in one
// patch keeps 64/(64 + 32) of its noise at the last β), so a band of p − 1 pixels stays noisy: −0.4 to −0.8 dB on
// 256² images (Set12 01–03, σ 25), and the published EPLL figures are those of the second form.
//
// Inputs: noisy y, patch_sum from epll_z_step, λ > 0, β ≥ 0, patch size p, the weighting.
// Output: the new image.
Eigen::MatrixXf epll_x_step(const Eigen::MatrixXf& noisy, const Eigen::MatrixXf& patch_sum, double lambda, double beta,
                            int patch_size, bool exact_count = true);

// The x-step when the z-step used only the patches of a grid (make_patch_grid.h; patch sub-sampling), each standing
// for patch_weight patches of the full set (its inverse density: s_y·s_x for strides s_y, s_x). c_j = how many of
// the grid's patches cover pixel j (patch_cover_counts along each axis, multiplied).
//   exact_count = true: the minimiser of  λ/2 ‖y − x‖² + wβ/2 Σ_{i ∈ grid} ‖P_i x − z_i‖²  (w = patch_weight),
//     x_j = (λ y_j + wβ patch_sum_j) / (λ + wβ c_j);
//   exact_count = false: Zoran & Weiss's step on the grid's own average a_j = patch_sum_j / c_j, the minimiser of
//     λ/2 ‖y − x‖² + p²β/2 Σ_j (x_j − a_j)²,   x_j = (λ y_j + β p² a_j) / (λ + β p²)   (w plays no part).
// Both are the steps above for the full grid and w = 1. For a stride dividing p, w c_j = p² in the interior, so the
// two still agree there; for s = 3 the interior counts vary (4, 6 or 9 patches per pixel) and only the second form
// weighs every pixel alike.
// Throws mrf3d::Error as above, on patch_weight ≤ 0, or if the grid leaves a pixel uncovered.
Eigen::MatrixXf epll_x_step(const Eigen::MatrixXf& noisy, const Eigen::MatrixXf& patch_sum, const PatchGrid& grid,
                            double lambda, double beta, int patch_size, bool exact_count, double patch_weight);

}  // namespace mrf3d

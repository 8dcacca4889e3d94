#pragma once
// The EPLL z-step (seed eq. 5.16) when every patch's component is already chosen (by an index), organised for
// speed: the image's overlapping patches are extracted once into a flat N×d matrix (extract_grid_patches), the
// patches are grouped by component over the whole image (counting sort), and each component's group is filtered
// by large matrix products (blocks of 256 patches), then summed back into image space.
//
// Patch order and layout as epll_steps.h: patch index x0·(H − p + 1) + y0, inside a patch column-major (dx·p + dy).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/make_patch_grid.h"
#include "mrf3d/restore/simd_kernel.h"

namespace mrf3d {

// Every overlapping p×p patch of x with its mean removed, one per row (N × p², N = (H−p+1)(W−p+1)), and the means.
// Throws mrf3d::Error if x is smaller than p×p or p < 1. Parallel over patch columns.
void extract_grid_patches(const Eigen::MatrixXf& x, int p, RowMatrixXf& patches, Eigen::VectorXf& means);

// The same for the patches of a grid (make_patch_grid.h; |ys|·|xs| rows, patch index ix·|ys| + iy). The full grid
// gives the function above's output. Throws also on origins not ascending or outside the image.
void extract_grid_patches(const Eigen::MatrixXf& x, int p, const PatchGrid& grid, RowMatrixXf& patches,
                          Eigen::VectorXf& means);

// The Wiener filters Σ_k (Σ_k + sI)⁻¹ = U diag(g) Uᵀ, g = λ/(λ + s), of one β (s = 1/β) for the components in use,
// each either as one d×d matrix or, where few g are above `tolerance`, as the rank-r product U_r (diag(g_r) U_rᵀ)
// (cheaper when 2r < d). tolerance = 0 keeps every direction (exact up to float rounding).
// Flat tail (flat_tail_rank r > 0, the covariance of score_epll_component_flat_tail.h: r exact directions, the rest
// at their mean eigenvalue λ̄, the DC null direction left out): W̃ = g_τ I + U_r diag(g_r − g_τ) U_rᵀ with
// g_τ = λ̄/(λ̄ + s), 2·r·d + d per patch instead of d². On DC-free patches W̃ c is the flat covariance's exact
// Wiener filter. Where fewer than r gains pass `tolerance` the truncated form is kept (cheaper and closer).
struct WienerBank {
  double beta = 0;                      // β
  std::vector<Eigen::MatrixXf> full;    // per component: d×d matrix, or empty when low-rank / unused
  std::vector<Eigen::MatrixXf> basis;   // per component: d×r U_r (low-rank form), else empty
  std::vector<Eigen::MatrixXf> scaled;  // per component: r×d diag(g_r − g_τ) U_rᵀ (low-rank form), else empty
  std::vector<float> tail_gain;         // per component: g_τ of the flat tail (0 = none, the truncated form)
};

// Inputs: prior, β > 0, used[k] != 0 for the components to prepare (size K; empty = all), tolerance ≥ 0,
// flat_tail_rank r ≥ 0 (0 = off; r ≥ the non-null directions = no tail).
// Throws mrf3d::Error on β ≤ 0, a negative tolerance or rank, or a size mismatch.
WienerBank prepare_wiener_bank(const GaussianMixture& gmm, double beta, const std::vector<std::uint8_t>& used,
                               double tolerance, int flat_tail_rank = 0);

// z-step with given components: z_i = m_i 1 + W_{k_i} c_i for every patch, patch_sum = Σ_i P_iᵀ z_i.
//
// Inputs:
//   height, width  image size (patches come from an H×W image)
//   patches        N×d from extract_grid_patches; overwritten with the filtered DC-free patches W_k c_i
//   means          the patches' means
//   components     N values in [0, K), each prepared in bank
//   bank           prepare_wiener_bank for the current β
// Output: patch_sum, H×W. The result does not depend on the thread count.
// Throws mrf3d::Error on a size mismatch, a component out of range or not prepared.
void epll_z_step_by_component(int height, int width, RowMatrixXf& patches, const Eigen::VectorXf& means,
                              const std::vector<std::int32_t>& components, const WienerBank& bank,
                              Eigen::MatrixXf& patch_sum);

// The same for the patches of a grid (extract_grid_patches with that grid): patch_sum = Σ_{i ∈ grid} P_iᵀ z_i.
// The full grid gives the function above's output bit for bit. `kernel` (simd_kernel.h): the d×d filters of 8×8
// patches run an AVX2 + FMA kernel where chosen (equal to the portable GEMMs up to float rounding).
void epll_z_step_by_component(int height, int width, const PatchGrid& grid, RowMatrixXf& patches,
                              const Eigen::VectorXf& means, const std::vector<std::int32_t>& components,
                              const WienerBank& bank, Eigen::MatrixXf& patch_sum,
                              SimdKernel kernel = SimdKernel::kAuto);

}  // namespace mrf3d

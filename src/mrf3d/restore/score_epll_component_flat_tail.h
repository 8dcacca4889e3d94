#pragma once
// The FEPLL "flat tail" approximation (Parameswaran et al. 2019) of the dominant-Gaussian score of seed eq. 5.9, for
// rescoring the indexed shortlist cheaply: each covariance keeps its r largest eigen-directions exactly and the
// remaining ones are replaced by their mean eigenvalue λ̄,
//   Σ̃_k = U_r diag(λ_1..λ_r) U_rᵀ + λ̄_k (I − U_r U_rᵀ),
// and the score is the exact log π_k + log N(c; 0, Σ̃_k + sI) (s = 1/β, constant −(d/2) log 2π dropped):
//   −½ ‖whiten_k c‖² ≈ −½ [Σ_{j≤r} (u_jᵀc)²/(λ_j + s) + (‖c‖² − Σ_{j≤r} (u_jᵀc)²)/(λ̄_k + s)]
//   −½ log|Σ_k + sI| ≈ −½ [Σ_{j≤r} log(λ_j + s) + t log(λ̄_k + s)]                    (t tail directions)
// Cost r·d per (patch, component) instead of d². The exact reference (epll_steps.h) never uses this.
//
// Patches are DC-removed, so a prior trained on them has one null direction (eigenvalue ≈ the EM regularisation,
// eigenvector ∝ 1): where a component's smallest eigenvector is that DC direction it stays out of the tail (it
// would drag λ̄ down although no patch has energy there); its log-determinant term is kept exactly.
#include <Eigen/Core>
#include <vector>

#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/simd_kernel.h"

namespace mrf3d {

// Per-β flat-tail factors, per component k with a_j = 1/(λ_j + s) and tail weight w = 1/(λ̄_k + s) (a_j ≤ w, as
// λ_j ≥ λ̄_k): the quadratic term w ‖c‖² + Σ_{j≤r} (a_j − w)(u_jᵀc)² = w ‖c‖² + sign_k ‖head_k c‖² with
//   head_k = diag(√(w − a_j)) U_rᵀ, sign_k = −1        (a tail), or
//   head_k = diag(√a_j) U_rᵀ, sign_k = +1, w = 0        (no tail: the exact whitening)
struct EpllFlatTailStage {
  double beta = 0;                    // β
  int rank = 0;                       // r (at most the non-null directions of each component)
  std::vector<Eigen::MatrixXf> head;  // K r×d
  Eigen::VectorXf head_sign;          // K values ±1 (see above)
  Eigen::VectorXf tail_weight;        // K values w (0 where the tail is empty)
  Eigen::VectorXf log_norm;           // K values log π_k − ½ log|Σ̃_k + sI|
  // The heads again, transposed and padded for the pointer overload below: K contiguous blocks of d × lanes
  // floats, block k's element (i, j) = head_k(j, i), rows j ≥ head_k.rows() zero (they add 0 to ‖head_k c‖²);
  // lanes = rank rounded up to 8 (one AVX2 register per 8 rows).
  int lanes = 0;
  std::vector<float> heads_by_dim;  // K·d·lanes
};

// Inputs: prior (eigenvalues ascending), β > 0, rank r in [1, d]; r ≥ the non-null directions = no tail (the exact
// score up to float rounding). Parallel over components. Throws mrf3d::Error on β ≤ 0 or r outside [1, d].
EpllFlatTailStage prepare_epll_flat_tail_stage(const GaussianMixture& gmm, double beta, int rank);

// scores(j) = log_norm_k − ½ (sign_k ‖head_k c_j‖² + w_k ‖c_j‖²) for a block of DC-removed patches.
// Inputs: stage, component k, patches d×b (one per column), squared_norms (b values ‖c_j‖²).
// Outputs: scores (b values, higher = more probable); work: scratch r×b, reused across calls.
// Throws nothing; sizes are the caller's responsibility (Eigen asserts in debug builds).
void score_epll_component_flat_tail(const EpllFlatTailStage& stage, int k,
                                    const Eigen::Ref<const Eigen::MatrixXf>& patches,
                                    const Eigen::Ref<const Eigen::RowVectorXf>& squared_norms,
                                    Eigen::Ref<Eigen::RowVectorXf> scores, Eigen::MatrixXf& work);

// The same scores for patches given by pointers (no gather; the shortlist's rescoring of a tile of patches):
//   scores[e] = log_norm_k − ½ (sign_k ‖head_k c_e‖² + w_k ‖c_e‖²), c_e = patches[e] (d floats, DC-removed).
// Inputs: stage, component k, patches (count pointers), squared_norms (count values ‖c_e‖²), kernel.
// Output: scores (count values). Equal to the overload above up to float rounding (the kernels sum in other
// orders); kernel: simd_kernel.h. Throws mrf3d::Error as use_avx2_kernel; sizes are the caller's responsibility.
void score_epll_component_flat_tail(const EpllFlatTailStage& stage, int k, const float* const* patches,
                                    const float* squared_norms, int count, float* scores,
                                    SimdKernel kernel = SimdKernel::kAuto);

}  // namespace mrf3d

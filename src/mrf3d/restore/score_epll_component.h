#pragma once
// The dominant-Gaussian score of seed eq. 5.9 for one component and a block of patches — the one implementation
// used by the exact brute-force z-step (epll_steps.h: every component) and by the indexed shortlist
// (rescore_epll_shortlist.h: only each patch's candidate components).
#include <Eigen/Core>

#include "mrf3d/restore/epll_steps.h"

namespace mrf3d {

// scores(j) = log π_k − ½ log|Σ_k + I/β| − ½ c_jᵀ (Σ_k + I/β)⁻¹ c_j  (log N(c_j; 0, Σ_k + I/β) + log π_k, up to
// the constant −(d/2) log 2π shared by every k), computed as log_norm_k − ½ ‖whiten_k c_j‖² by one matrix product.
//
// Inputs:
//   stage    prepare_epll_stage for the current β (whiten and log_norm of component k filled)
//   k        component, 0 ≤ k < K
//   patches  d×b, one DC-removed patch per column
// Outputs:
//   scores   b values (higher = more probable)
//   work     scratch d×b matrix, resized as needed (reuse it across calls)
// Throws nothing; sizes are the caller's responsibility (checked by Eigen asserts in debug builds).
void score_epll_component(const EpllStage& stage, int k, const Eigen::Ref<const Eigen::MatrixXf>& patches,
                          Eigen::Ref<Eigen::RowVectorXf> scores, Eigen::MatrixXf& work);

}  // namespace mrf3d

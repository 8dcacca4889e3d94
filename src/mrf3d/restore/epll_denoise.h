#pragma once
// Exact EPLL denoising (Zoran & Weiss 2011) by half-quadratic splitting with brute-force dominant-Gaussian
// selection over all K components (seed ch. 5: eqs. 5.5, 5.9, 5.16, 5.17). The reference for the indexed method.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <vector>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

// Chooses the dominant component of every patch of x (patch order of epll_steps.h) for one stage, in place of the
// brute-force argmax of eq. 5.9 (e.g. an indexed approximation). components arrives empty and must leave with one
// entry in [0, K) per patch.
using EpllComponentSelector =
    std::function<void(const Eigen::MatrixXf& x, const EpllStage& stage, std::vector<std::int32_t>& components)>;
// Sees every z-step: its input x, the stage, and the component of every patch that the z-step used.
using EpllZStepObserver =
    std::function<void(const Eigen::MatrixXf& x, const EpllStage& stage, const std::vector<std::int32_t>& components)>;

// Options of epll_denoise. The defaults are those of Zoran & Weiss's EPLLhalfQuadraticSplit denoising demo.
struct EpllOptions {
  std::vector<double> beta_factors{1, 4, 8, 16, 32};  // β = factor / σ², one stage each, in this order
  int iterations_per_beta = 1;                        // z-step + x-step pairs per β
  double lambda_factor = 0;                           // λ = lambda_factor / σ²; 0 = d (= p², Zoran–Weiss)
  bool exact_count_x_step = false;                    // x-step: exact minimiser (true) or Zoran–Weiss's (epll_x_step)
  bool keep_components = false;                       // record k* of every patch in every iteration
  std::function<void()> on_iteration;                 // called after each z/x iteration (progress)
  EpllComponentSelector select_components;            // empty: exact (brute-force) selection
  EpllZStepObserver on_z_step;                        // optional observer (training data for an index)
};

// What epll_denoise did and how long it took.
struct EpllDiagnostics {
  double seconds = 0;                                 // whole call
  double precompute_seconds = 0;                      // prepare_epll_stage, all stages
  double z_step_seconds = 0;                          // selection + Wiener filter + patch sums, all iterations
  double selection_seconds = 0;                       // select_components calls alone (part of z_step_seconds)
  double x_step_seconds = 0;                          // x-steps, all iterations
  std::int64_t patches = 0;                           // overlapping patches per iteration (mean, with sub-sampling)
  std::vector<double> betas;                          // β of each iteration
  std::vector<std::vector<std::int32_t>> components;  // k* per patch per iteration (keep_components only)
};

// Denoises a grey image corrupted by white Gaussian noise of standard deviation sigma.
//
// Per iteration with β (seed eq. 5.5, A = I): z-step for every overlapping p×p patch (epll_steps.h: DC removed,
// k* = argmax_k π_k N(·; 0, Σ_k + I/β) over all K, Wiener filter, DC put back), then the closed-form x-step
// x = (λ y + β Σ_i P_iᵀ z_i) / (λ + β c) with c the per-pixel patch count, λ = lambda_factor / σ². The first
// z-step starts from x = y. No clamping.
//
// Inputs:
//   noisy    H×W grey image on the scale of the prior (restore/ uses [0, 1]); H, W ≥ p; finite
//   sigma    noise standard deviation on the same scale (25/255 for σ = 25 on 8-bit), > 0
//   gmm      zero-mean patch prior with d = p²
//   options  see EpllOptions
// Outputs:
//   returns      the denoised image (H×W)
//   diagnostics  optional timings / chosen components
// Throws mrf3d::Error on σ ≤ 0, an image smaller than a patch, non-finite pixels, or a prior whose dimension is
// not a square.
Eigen::MatrixXf epll_denoise(const Eigen::MatrixXf& noisy, float sigma, const GaussianMixture& gmm,
                             const EpllOptions& options = {}, EpllDiagnostics* diagnostics = nullptr);

}  // namespace mrf3d

#pragma once
// The half-quadratic splitting loop that exact EPLL denoising (epll_denoise.h) and deblurring (epll_deblur.h) share:
// for every β of the schedule, iterations_per_beta times, the z-step (brute force, or options.select_components),
// the hooks, then the task's own x-step. One loop, so timings, hooks and diagnostics mean the same in both.
#include <Eigen/Core>
#include <functional>
#include <string>

#include "mrf3d/restore/epll_denoise.h"

namespace mrf3d {

// The task's x-step: the new image from the stage, its β and the z-step's patch sum Σ_i P_iᵀ z_i.
using EpllXStep = std::function<Eigen::MatrixXf(const EpllStage& stage, double beta, const Eigen::MatrixXf& patch_sum)>;

// Inputs:
//   observation  the degraded image (the first z-step starts from it); at least one patch in size
//   variance     σ² on the prior's scale (β = factor / σ²)
//   gmm          the prior; options: schedule, selector and hooks (EpllOptions)
//   x_step       the task's x-step
//   what         prefixes error messages ("EPLL", "EPLL deblurring")
// Output: the restored image; diag receives the timings, β per iteration and (keep_components) the components,
// except diag.seconds, which the caller sets. Throws mrf3d::Error if the image is smaller than a patch.
Eigen::MatrixXf run_epll_half_quadratic(const Eigen::MatrixXf& observation, double variance, const GaussianMixture& gmm,
                                        const EpllOptions& options, const EpllXStep& x_step, const std::string& what,
                                        EpllDiagnostics& diag);

}  // namespace mrf3d

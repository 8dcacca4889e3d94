#include "mrf3d/restore/epll_deblur.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/run_epll_half_quadratic.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d {

EpllOptions epll_deblur_options() {
  EpllOptions o;
  // Zoran & Weiss: betas = 50 * [1 2 4 8 16 32 64] at noiseSD = 0.01, i.e. factor = β σ² = 0.005 · 2^j.
  o.beta_factors = {0.005, 0.01, 0.02, 0.04, 0.08, 0.16, 0.32};
  o.iterations_per_beta = 1;
  o.lambda_factor = 0;  // λ = 64 / σ² (d / σ²), as the demo's 64/noiseSD^2
  return o;
}

Eigen::MatrixXf patch_count_image(int height, int width, int patch_size) {
  const auto counts_1d = [patch_size](int n) {
    Eigen::VectorXf c(n);
    for (int i = 0; i < n; ++i) {
      const int first = std::max(0, i - patch_size + 1), last = std::min(i, n - patch_size);
      c(i) = static_cast<float>(std::max(0, last - first + 1));
    }
    return c;
  };
  return counts_1d(height) * counts_1d(width).transpose();
}

Eigen::MatrixXf epll_deblur(const Eigen::MatrixXf& blurred, const BlurKernel& kernel, float sigma,
                            const GaussianMixture& gmm, const EpllOptions& options,
                            const EpllDeconvolutionOptions& x_step, EpllDiagnostics* diagnostics) {
  const auto t_start = std::chrono::steady_clock::now();
  if (!(sigma > 0) || !std::isfinite(sigma))
    throw Error("EPLL deblurring: sigma must be positive, got " + std::to_string(sigma));
  if (gmm.size() < 1) throw Error("EPLL deblurring: empty prior");
  if (!blurred.allFinite()) throw Error("EPLL deblurring: the image holds NaN or infinity");
  if (options.iterations_per_beta < 1) throw Error("EPLL deblurring: iterations_per_beta must be >= 1");
  if (x_step.cg_iterations < 0) throw Error("EPLL deblurring: cg_iterations must be >= 0");
  if (kernel.weights.size() == 0) throw InputError(kernel.source, "", "the kernel is empty");
  if (kernel.weights.rows() > blurred.rows() || kernel.weights.cols() > blurred.cols())
    throw InputError(kernel.source, "",
                     "the " + std::to_string(kernel.weights.cols()) + "x" + std::to_string(kernel.weights.rows()) +
                         " kernel is larger than the " + std::to_string(blurred.cols()) + "x" +
                         std::to_string(blurred.rows()) + " image");
  const double var = double(sigma) * sigma;
  const double lambda = (options.lambda_factor > 0 ? options.lambda_factor : double(gmm.dim())) / var;
  DeconvolutionCgOptions cg;
  cg.boundary = x_step.fft.boundary;
  cg.max_iterations = std::max(1, x_step.cg_iterations);
  cg.tolerance = 1e-9;  // the iteration count is the stop
  EpllDiagnostics diag;
  Eigen::MatrixXf weight;  // patches covering each pixel, made at the first x-step (it needs the patch size)
  const EpllXStep step = [&](const EpllStage& stage, double beta, const Eigen::MatrixXf& patch_sum) {
    if (weight.size() == 0) weight = patch_count_image(int(blurred.rows()), int(blurred.cols()), stage.patch_size);
    const Eigen::MatrixXf zbar = patch_sum.cwiseQuotient(weight);  // every pixel is covered: weight ≥ 1
    Eigen::MatrixXf x = fft_deconvolve_step(blurred, kernel, zbar, weight, float(lambda), float(beta), x_step.fft);
    if (x_step.cg_iterations > 0)
      x = solve_deconvolution_step_cg(blurred, kernel, zbar, weight, float(lambda), float(beta), x, cg);
    return x;
  };
  Eigen::MatrixXf x = run_epll_half_quadratic(blurred, var, gmm, options, step, "EPLL deblurring", diag);
  diag.seconds = seconds_since(t_start);
  if (diagnostics) *diagnostics = std::move(diag);
  return x;
}

}  // namespace mrf3d

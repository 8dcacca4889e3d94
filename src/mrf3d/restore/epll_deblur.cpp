#include "mrf3d/restore/epll_deblur.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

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
  Eigen::MatrixXf x = blurred, patch_sum, weight;
  for (double factor : options.beta_factors) {
    const double beta = factor / var;
    auto t0 = std::chrono::steady_clock::now();
    const EpllStage stage = prepare_epll_stage(gmm, beta);
    diag.precompute_seconds += since(t0);
    const int p = stage.patch_size;
    if (blurred.rows() < p || blurred.cols() < p)
      throw Error("EPLL deblurring: image " + std::to_string(blurred.cols()) + "x" + std::to_string(blurred.rows()) +
                  " is smaller than a " + std::to_string(p) + "x" + std::to_string(p) + " patch");
    if (weight.size() == 0) weight = patch_count_image(int(blurred.rows()), int(blurred.cols()), p);
    diag.patches = std::int64_t{blurred.rows() - p + 1} * (blurred.cols() - p + 1);
    for (int it = 0; it < options.iterations_per_beta; ++it) {
      t0 = std::chrono::steady_clock::now();
      std::vector<std::int32_t> chosen;
      const bool want_chosen = options.keep_components || bool(options.on_z_step);
      if (options.select_components) {
        options.select_components(x, stage, chosen);
        diag.selection_seconds += since(t0);
        epll_z_step(x, stage, patch_sum, &chosen, nullptr);
      } else {
        epll_z_step(x, stage, patch_sum, nullptr, want_chosen ? &chosen : nullptr);
      }
      diag.z_step_seconds += since(t0);
      if (options.on_z_step) options.on_z_step(x, stage, chosen);
      t0 = std::chrono::steady_clock::now();
      const Eigen::MatrixXf zbar = patch_sum.cwiseQuotient(weight);  // every pixel is covered: weight ≥ 1
      x = fft_deconvolve_step(blurred, kernel, zbar, weight, float(lambda), float(beta), x_step.fft);
      if (x_step.cg_iterations > 0)
        x = solve_deconvolution_step_cg(blurred, kernel, zbar, weight, float(lambda), float(beta), x, cg);
      diag.x_step_seconds += since(t0);
      diag.betas.push_back(beta);
      if (options.keep_components) diag.components.push_back(std::move(chosen));
      if (options.on_iteration) options.on_iteration();
    }
  }
  diag.seconds = since(t_start);
  if (diagnostics) *diagnostics = std::move(diag);
  return x;
}

}  // namespace mrf3d

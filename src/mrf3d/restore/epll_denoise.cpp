#include "mrf3d/restore/epll_denoise.h"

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

Eigen::MatrixXf epll_denoise(const Eigen::MatrixXf& noisy, float sigma, const GaussianMixture& gmm,
                             const EpllOptions& options, EpllDiagnostics* diagnostics) {
  const auto t_start = std::chrono::steady_clock::now();
  if (!(sigma > 0) || !std::isfinite(sigma)) throw Error("EPLL: sigma must be positive, got " + std::to_string(sigma));
  if (gmm.size() < 1) throw Error("EPLL: empty prior");
  if (!noisy.allFinite()) throw Error("EPLL: the image holds NaN or infinity");
  if (options.iterations_per_beta < 1) throw Error("EPLL: iterations_per_beta must be >= 1");
  const double var = double(sigma) * sigma;
  const double lambda = (options.lambda_factor > 0 ? options.lambda_factor : double(gmm.dim())) / var;
  EpllDiagnostics diag;
  Eigen::MatrixXf x = noisy, patch_sum;
  for (double factor : options.beta_factors) {
    const double beta = factor / var;
    auto t0 = std::chrono::steady_clock::now();
    const EpllStage stage = prepare_epll_stage(gmm, beta);
    diag.precompute_seconds += since(t0);
    const int p = stage.patch_size;
    if (noisy.rows() < p || noisy.cols() < p)
      throw Error("EPLL: image " + std::to_string(noisy.cols()) + "x" + std::to_string(noisy.rows()) +
                  " is smaller than a " + std::to_string(p) + "x" + std::to_string(p) + " patch");
    diag.patches = std::int64_t{noisy.rows() - p + 1} * (noisy.cols() - p + 1);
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
      x = epll_x_step(noisy, patch_sum, lambda, beta, p);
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

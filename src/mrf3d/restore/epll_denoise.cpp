#include "mrf3d/restore/epll_denoise.h"

#include <chrono>
#include <cmath>
#include <string>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/run_epll_half_quadratic.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d {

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
  const EpllXStep x_step = [&](const EpllStage& stage, double beta, const Eigen::MatrixXf& patch_sum) {
    return epll_x_step(noisy, patch_sum, lambda, beta, stage.patch_size, options.exact_count_x_step);
  };
  Eigen::MatrixXf x = run_epll_half_quadratic(noisy, var, gmm, options, x_step, "EPLL", diag);
  diag.seconds = seconds_since(t_start);
  if (diagnostics) *diagnostics = std::move(diag);
  return x;
}

}  // namespace mrf3d

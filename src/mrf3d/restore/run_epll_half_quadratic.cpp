#include "mrf3d/restore/run_epll_half_quadratic.h"

#include <chrono>
#include <cstdint>
#include <vector>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d {

Eigen::MatrixXf run_epll_half_quadratic(const Eigen::MatrixXf& observation, double variance, const GaussianMixture& gmm,
                                        const EpllOptions& options, const EpllXStep& x_step, const std::string& what,
                                        EpllDiagnostics& diag) {
  Eigen::MatrixXf x = observation, patch_sum;
  for (double factor : options.beta_factors) {
    const double beta = factor / variance;
    auto t0 = std::chrono::steady_clock::now();
    const EpllStage stage = prepare_epll_stage(gmm, beta);
    diag.precompute_seconds += seconds_since(t0);
    const int p = stage.patch_size;
    if (observation.rows() < p || observation.cols() < p)
      throw Error(what + ": image " + std::to_string(observation.cols()) + "x" + std::to_string(observation.rows()) +
                  " is smaller than a " + std::to_string(p) + "x" + std::to_string(p) + " patch");
    diag.patches = std::int64_t{observation.rows() - p + 1} * (observation.cols() - p + 1);
    for (int it = 0; it < options.iterations_per_beta; ++it) {
      t0 = std::chrono::steady_clock::now();
      std::vector<std::int32_t> chosen;
      const bool want_chosen = options.keep_components || bool(options.on_z_step);
      if (options.select_components) {
        options.select_components(x, stage, chosen);
        diag.selection_seconds += seconds_since(t0);
        epll_z_step(x, stage, patch_sum, &chosen, nullptr);
      } else {
        epll_z_step(x, stage, patch_sum, nullptr, want_chosen ? &chosen : nullptr);
      }
      diag.z_step_seconds += seconds_since(t0);
      if (options.on_z_step) options.on_z_step(x, stage, chosen);
      t0 = std::chrono::steady_clock::now();
      x = x_step(stage, beta, patch_sum);
      diag.x_step_seconds += seconds_since(t0);
      diag.betas.push_back(beta);
      if (options.keep_components) diag.components.push_back(std::move(chosen));
      if (options.on_iteration) options.on_iteration();
    }
  }
  return x;
}

}  // namespace mrf3d

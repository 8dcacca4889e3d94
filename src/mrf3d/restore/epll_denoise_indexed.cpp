#include "mrf3d/restore/epll_denoise_indexed.h"

#include <chrono>
#include <cmath>
#include <string>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/restore/extend_shortlist_with_previous_labels.h"
#include "mrf3d/restore/rescore_epll_shortlist.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d {

Eigen::MatrixXf epll_denoise_indexed(const Eigen::MatrixXf& noisy, float sigma, const GaussianMixture& gmm,
                                     const EpllComponentIndex& index, const EpllOptions& options,
                                     const IndexedEpllOptions& indexed, EpllDiagnostics* diagnostics) {
  const auto t_start = std::chrono::steady_clock::now();
  if (!(sigma > 0) || !std::isfinite(sigma)) throw Error("EPLL: sigma must be positive, got " + std::to_string(sigma));
  if (gmm.size() < 1) throw Error("EPLL: empty prior");
  if (index.empty()) throw Error("indexed EPLL: the index is empty");
  if (index.components() != gmm.size() || index.dim() != gmm.dim())
    throw Error("indexed EPLL: the index was built for another prior (K = " + std::to_string(index.components()) +
                ", d = " + std::to_string(index.dim()) + ")");
  if (indexed.shortlist < 1 || indexed.shortlist > gmm.size())
    throw Error("indexed EPLL: shortlist " + std::to_string(indexed.shortlist) + " is not in 1.." +
                std::to_string(gmm.size()));
  if (indexed.rescore_rank < 0)
    throw Error("indexed EPLL: rescore rank must be >= 0, got " + std::to_string(indexed.rescore_rank));
  if (indexed.zstep_rank < 0)
    throw Error("indexed EPLL: z-step rank must be >= 0, got " + std::to_string(indexed.zstep_rank));
  if (indexed.full_scan_iterations < 0)
    throw Error("indexed EPLL: full-scan iterations must be >= 0, got " + std::to_string(indexed.full_scan_iterations));
  if (indexed.patch_stride_y < 1 || indexed.patch_stride_x < 1)
    throw Error("indexed EPLL: patch strides must be >= 1, got " + std::to_string(indexed.patch_stride_y) + "x" +
                std::to_string(indexed.patch_stride_x));
  if (!noisy.allFinite()) throw Error("EPLL: the image holds NaN or infinity");
  if (options.iterations_per_beta < 1) throw Error("EPLL: iterations_per_beta must be >= 1");
  const int d = gmm.dim(), p = static_cast<int>(std::lround(std::sqrt(double(d))));
  if (p * p != d) throw Error("EPLL: the prior's dimension is not a square");
  const int h = static_cast<int>(noisy.rows()), w = static_cast<int>(noisy.cols());
  if (h < p || w < p)
    throw Error("EPLL: image " + std::to_string(w) + "x" + std::to_string(h) + " is smaller than a " +
                std::to_string(p) + "x" + std::to_string(p) + " patch");
  const double var = double(sigma) * sigma;
  const double lambda = (options.lambda_factor > 0 ? options.lambda_factor : double(d)) / var;
  EpllDiagnostics diag;
  diag.patches = std::int64_t{h - p + 1} * (w - p + 1);
  Eigen::MatrixXf x = noisy, patch_sum;
  RowMatrixXf patches;
  Eigen::VectorXf means;
  std::vector<std::int32_t> chosen, candidates, previous_chosen;
  std::vector<float> candidate_costs;
  PatchGrid previous_grid;
  const int top = indexed.shortlist;
  const bool flat_tail = top > 1 && indexed.rescore_rank > 0 && indexed.rescore_rank < d;
  const int zstep_rank = indexed.zstep_rank < d ? indexed.zstep_rank : 0;
  std::vector<std::uint8_t> used(static_cast<std::size_t>(gmm.size()));
  const int sy = indexed.patch_stride_y, sx = indexed.patch_stride_x;
  const bool strided = sy > 1 || sx > 1;
  const PatchGrid full_grid = make_patch_grid(h, w, p);
  PatchGrid grid = full_grid;
  int iteration = 0;
  std::int64_t grid_patches = 0;  // summed over iterations (strided grids differ in size)
  for (double factor : options.beta_factors) {
    const double beta = factor / var;
    // Only β and p, unless a shortlist is rescored (whitening and log-normalisers; the Wiener filters come from
    // the bank of the components in use).
    // From the cache when given (shared across images and calls), else prepared for this call.
    std::shared_ptr<const EpllStage> scoring;
    std::shared_ptr<const EpllFlatTailStage> tail_stage, full_stage;  // full: rank d, the exact score (full scans)
    std::shared_ptr<const WienerBank> cached_bank;
    {
      const auto t0 = std::chrono::steady_clock::now();
      const auto flat_tail_stage = [&](int rank) {
        return indexed.cache ? indexed.cache->flat_tail_stage(beta, rank)
                             : std::make_shared<const EpllFlatTailStage>(prepare_epll_flat_tail_stage(gmm, beta, rank));
      };
      if (top > 1 && flat_tail)
        tail_stage = flat_tail_stage(indexed.rescore_rank);
      else if (top > 1)
        scoring = indexed.cache ? indexed.cache->scoring_stage(beta)
                                : std::make_shared<const EpllStage>(prepare_epll_stage(gmm, beta, false));
      if (top > 1 && !flat_tail && indexed.full_scan_iterations > 0) full_stage = flat_tail_stage(d);
      if (indexed.cache) cached_bank = indexed.cache->wiener_bank(beta, indexed.wiener_tolerance, zstep_rank);
      diag.precompute_seconds += seconds_since(t0);
    }
    EpllStage stage;  // β and p for on_z_step; the scoring factors live in `scoring`
    stage.beta = beta;
    stage.patch_size = p;
    for (int it = 0; it < options.iterations_per_beta; ++it) {
      auto t0 = std::chrono::steady_clock::now();
      if (strided) {
        int oy = 0, ox = 0;
        patch_grid_offsets(iteration, sy, sx, oy, ox);
        grid = make_patch_grid(h, w, p, sy, sx, oy, ox);
      }
      grid_patches += grid.size();
      ++iteration;
      extract_grid_patches(x, p, grid, patches, means);
      const int grid_rows = static_cast<int>(grid.ys.size());
      const auto t1 = std::chrono::steady_clock::now();
      if (top == 1) {
        index.search(patches, means, grid_rows, beta, indexed.search, chosen);
      } else if (iteration <= indexed.full_scan_iterations) {
        select_epll_components_flat_tail(patches, flat_tail ? *tail_stage : *full_stage, chosen);
      } else {
        const bool extend = indexed.previous_label_radius >= 0 && !previous_chosen.empty();
        index.search(patches, means, grid_rows, beta, indexed.search, top, candidates,
                     extend ? &candidate_costs : nullptr);
        if (extend)
          extend_shortlist_with_previous_labels(candidates, candidate_costs, top, grid, previous_grid, previous_chosen,
                                                indexed.previous_label_radius, gmm.size());
        if (flat_tail)
          rescore_epll_shortlist(patches, candidates, top, *tail_stage, chosen);
        else
          rescore_epll_shortlist(patches, candidates, top, *scoring, chosen);
      }
      if (top > 1 && indexed.previous_label_radius >= 0) {
        previous_chosen = chosen;
        previous_grid = grid;
      }
      diag.selection_seconds += seconds_since(t1);
      const auto t2 = std::chrono::steady_clock::now();
      WienerBank local_bank;
      if (!cached_bank) {  // only the components in use
        std::fill(used.begin(), used.end(), 0);
        for (std::int32_t k : chosen) used[static_cast<std::size_t>(k)] = 1;
        local_bank = prepare_wiener_bank(gmm, beta, used, indexed.wiener_tolerance, zstep_rank);
      }
      diag.precompute_seconds += seconds_since(t2);
      if (options.on_z_step) options.on_z_step(x, stage, chosen);
      epll_z_step_by_component(h, w, grid, patches, means, chosen, cached_bank ? *cached_bank : local_bank, patch_sum);
      diag.z_step_seconds += seconds_since(t0);
      t0 = std::chrono::steady_clock::now();
      // Each grid patch stands for sy·sx patches of the full set (the exact-count form's weight).
      x = epll_x_step(noisy, patch_sum, grid, lambda, beta, p, options.exact_count_x_step, double(sy) * sx);
      diag.x_step_seconds += seconds_since(t0);
      diag.betas.push_back(beta);
      if (options.keep_components) diag.components.push_back(chosen);
      if (options.on_iteration) options.on_iteration();
    }
  }
  if (iteration > 0) diag.patches = grid_patches / iteration;  // mean per iteration
  diag.seconds = seconds_since(t_start);
  if (diagnostics) *diagnostics = std::move(diag);
  return x;
}

}  // namespace mrf3d

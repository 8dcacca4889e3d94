#pragma once
// Per-β factors of indexed EPLL prepared once and shared by every iteration, image and call that meets the same β
// (the schedule repeats β for every image of one σ): the shortlist's scoring stage (whitening + log-normalisers,
// prepare_epll_stage without Wiener filters), its flat-tail stage (prepare_epll_flat_tail_stage) and the Wiener
// bank of all K components (prepare_wiener_bank). Each is exactly what the per-call preparation gives.
#include <map>
#include <memory>
#include <mutex>
#include <tuple>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"

namespace mrf3d {

// Thread-safe; entries are kept for the cache's lifetime (≈ 2·K·d² floats per β with the scoring stage). The
// prior must outlive the cache. Throws as the prepare functions.
class EpllStageCache {
 public:
  explicit EpllStageCache(const GaussianMixture& gmm) : gmm_(&gmm) {}

  std::shared_ptr<const EpllStage> scoring_stage(double beta);
  std::shared_ptr<const EpllFlatTailStage> flat_tail_stage(double beta, int rank);
  std::shared_ptr<const WienerBank> wiener_bank(double beta, double tolerance, int flat_tail_rank = 0);

 private:
  const GaussianMixture* gmm_;
  std::mutex mutex_;
  std::map<double, std::shared_ptr<const EpllStage>> scoring_;
  std::map<std::tuple<double, int>, std::shared_ptr<const EpllFlatTailStage>> flat_tail_;
  std::map<std::tuple<double, double, int>, std::shared_ptr<const WienerBank>> wiener_;
};

}  // namespace mrf3d

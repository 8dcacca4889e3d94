#include "mrf3d/restore/epll_methods.h"

#include <memory>
#include <string>

#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/epll_denoise_indexed.h"
#include "mrf3d/restore/epll_stage_cache.h"
#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/restore/rescore_epll_shortlist.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

std::shared_ptr<const EpllComponentIndex> load_index(const EpllMethodContext& c) {
  const std::filesystem::path path = c.index_path.empty() ? default_epll_index_path(c.prior_path) : c.index_path;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))  // the usual first stumble: the repository ships the prior, not its index
    throw InputError(path.string(), "",
                     "no EPLL index here; train one for this prior with `mrf3d gmm index --prior " +
                         c.prior_path.string() + " --images DIR` (data/priors/README.md) or give --index");
  return std::make_shared<const EpllComponentIndex>(EpllComponentIndex::load(path, *c.prior));
}

// shortlist = 1: the index's top choice; m > 1: its m best rescored exactly.
void check_shortlist(const EpllMethodContext& c, int shortlist) {
  if (shortlist < 1 || shortlist > c.prior->size())
    throw UsageError("EPLL shortlist " + std::to_string(shortlist) + " is not in 1.." +
                     std::to_string(c.prior->size()));
  if (c.rescore_rank < 0 || c.rescore_rank > c.prior->dim())
    throw UsageError("EPLL rescore rank " + std::to_string(c.rescore_rank) + " is not in 0.." +
                     std::to_string(c.prior->dim()));
  if (c.zstep_rank < 0 || c.zstep_rank > c.prior->dim())
    throw UsageError("EPLL z-step rank " + std::to_string(c.zstep_rank) + " is not in 0.." +
                     std::to_string(c.prior->dim()));
  if (c.full_scan_iterations < 0)
    throw UsageError("EPLL full-scan iterations must be >= 0, got " + std::to_string(c.full_scan_iterations));
  if (c.previous_label_radius < -1 || c.previous_label_radius > 64)
    throw UsageError("EPLL previous-label radius " + std::to_string(c.previous_label_radius) +
                     " is not in -1..64 (-1 = off)");
}

EpllComponentSelector indexed_selector(const EpllMethodContext& c, bool pairwise, int shortlist) {
  check_shortlist(c, shortlist);
  auto index = load_index(c);
  EpllIndexSearch search = c.search;
  search.pairwise = pairwise;
  const GaussianMixture* prior = c.prior;
  const int rank = c.rescore_rank > 0 && c.rescore_rank < prior->dim() ? c.rescore_rank : 0;
  auto cache = std::make_shared<EpllStageCache>(*prior);
  return [index, search, shortlist, rank, cache](const Eigen::MatrixXf& x, const EpllStage& stage,
                                                 std::vector<std::int32_t>& components) {
    RowMatrixXf patches;
    Eigen::VectorXf means;
    extract_grid_patches(x, stage.patch_size, patches, means);
    const int ny = static_cast<int>(x.rows()) - stage.patch_size + 1;
    if (shortlist == 1) {
      index->search(patches, means, ny, stage.beta, search, components);
    } else {
      std::vector<std::int32_t> candidates;
      index->search(patches, means, ny, stage.beta, search, shortlist, candidates);
      if (rank > 0)
        rescore_epll_shortlist(patches, candidates, shortlist, *cache->flat_tail_stage(stage.beta, rank), components);
      else
        rescore_epll_shortlist(patches, candidates, shortlist, stage, components);
    }
  };
}

EpllDenoiser indexed_denoiser(const EpllMethodContext& c, bool pairwise, int shortlist) {
  check_shortlist(c, shortlist);
  auto index = load_index(c);
  IndexedEpllOptions indexed;
  indexed.search = c.search;
  indexed.search.pairwise = pairwise;
  indexed.shortlist = shortlist;
  indexed.rescore_rank = c.rescore_rank;
  indexed.zstep_rank = c.zstep_rank;
  indexed.patch_stride_y = c.patch_stride_y;
  indexed.patch_stride_x = c.patch_stride_x;
  indexed.full_scan_iterations = c.full_scan_iterations;
  indexed.previous_label_radius = c.previous_label_radius;
  const GaussianMixture* prior = c.prior;
  // One cache per denoiser: every image and call of this method reuses the per-β factors.
  auto cache = std::make_shared<EpllStageCache>(*prior);
  indexed.cache = cache.get();
  return [index, indexed, prior, cache](const Eigen::MatrixXf& noisy, float sigma, const EpllOptions& options,
                                        EpllDiagnostics* diagnostics) {
    return epll_denoise_indexed(noisy, sigma, *prior, *index, options, indexed, diagnostics);
  };
}

}  // namespace

const std::vector<EpllMethod>& epll_methods() {
  static const std::vector<EpllMethod> methods{
      {"exact", "brute-force dominant Gaussian over all K components (Zoran & Weiss; seed eq. 5.9)", {}, {}},
      {"indexed",
       "per-beta index trees (seed Algorithm 4) + Potts cost-volume filter; index beside the prior (.epll-index)",
       [](const EpllMethodContext& c) { return indexed_selector(c, true, 1); },
       [](const EpllMethodContext& c) { return indexed_denoiser(c, true, 1); }},
      {"indexed-unary", "the indexed method's trees alone (leaf top-1, no pairwise term)",
       [](const EpllMethodContext& c) { return indexed_selector(c, false, 1); },
       [](const EpllMethodContext& c) { return indexed_denoiser(c, false, 1); }},
      {"indexed-shortlist",
       "the indexed method's m best components per patch (--shortlist, default 8) scored exactly by eq. 5.9, best "
       "kept (--rescore-rank r: flat-tail scores with r exact eigen-directions)",
       [](const EpllMethodContext& c) { return indexed_selector(c, true, c.shortlist); },
       [](const EpllMethodContext& c) { return indexed_denoiser(c, true, c.shortlist); }},
  };
  return methods;
}

const EpllMethod& find_epll_method(const std::string& name) {
  std::string known;
  for (const EpllMethod& m : epll_methods()) {
    if (m.name == name) return m;
    known += (known.empty() ? "" : ", ") + m.name;
  }
  throw UsageError("unknown EPLL method '" + name + "' (known: " + known + ")");
}

std::string describe_epll_methods() {
  std::string s;
  for (const EpllMethod& m : epll_methods()) s += (s.empty() ? "" : "; ") + m.name + ": " + m.description;
  return s;
}

EpllComponentSelector make_epll_selector(const std::string& name, const EpllMethodContext& context) {
  const EpllMethod& m = find_epll_method(name);
  if (context.prior == nullptr) throw Error("EPLL method " + name + ": no prior");
  return m.make_selector ? m.make_selector(context) : EpllComponentSelector{};
}

EpllDenoiser make_epll_denoiser(const std::string& name, const EpllMethodContext& context) {
  const EpllMethod& m = find_epll_method(name);
  if (context.prior == nullptr) throw Error("EPLL method " + name + ": no prior");
  if (m.make_denoiser) return m.make_denoiser(context);
  EpllComponentSelector selector = m.make_selector ? m.make_selector(context) : EpllComponentSelector{};
  const GaussianMixture* prior = context.prior;
  return [selector, prior](const Eigen::MatrixXf& noisy, float sigma, const EpllOptions& options,
                           EpllDiagnostics* diagnostics) {
    EpllOptions o = options;
    o.select_components = selector;
    return epll_denoise(noisy, sigma, *prior, o, diagnostics);
  };
}

}  // namespace mrf3d

#pragma once
// The named EPLL methods — ways of choosing the dominant Gaussian of every patch in the z-step (seed eq. 5.9) —
// shared by mrf3d denoise, mrf3d deblur, mrf3d eval restore and mrf3d-bench restore. Each entry supplies an
// EpllComponentSelector (epll_denoise.h) for the generic half-quadratic loops (deblurring); an empty selector is the
// exact brute-force scan over all K components. A method may also supply its own denoiser (the indexed methods use
// epll_denoise_indexed, whose z-step is grouped by component); make_epll_denoiser gives the one denoising path of a
// method. A new method is one more entry in epll_methods().
//
// Methods: "exact" (brute force), "indexed" (per-β trees + Potts cost-volume filter, EpllComponentIndex),
// "indexed-unary" (the same trees, leaf top-1, no pairwise term), "indexed-shortlist" (the trees + Potts filter
// propose EpllMethodContext::shortlist = m components per patch, the exact score of eq. 5.9 picks the best of them;
// m = 1 is "indexed", m = K exact selection). The indexed methods load the index from
// EpllMethodContext::index_path, or, when empty, default_epll_index_path(prior_path) (beside the prior).
#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

// Which restoration the selector is for (an index may be trained separately per task).
enum class EpllTask { kDenoise, kDeblur };

// What a method may use to build its selector.
// Default flat-tail rank of indexed-shortlist's rescoring for denoising: m = 8 with r = 8 stayed within 0.1 dB of
// exact EPLL on the Set12 crops of data/priors/README.md (01–03 at σ = 15, 25, 50; 04–06 at σ = 25) at about twice
// the speed of exact rescoring. Deblurring keeps exact rescoring (0): not measured there.
inline constexpr int kDefaultEpllRescoreRank = 8;

// Denoising defaults of indexed-shortlist in mrf3d denoise, eval restore --task denoise and mrf3d-bench restore
// (data/priors/README.md, rounds 4 and 6): with Zoran & Weiss's x-step m = 8 on every patch lost 0.4 dB to exact
// EPLL on the Set12 crops; m = 64 on a stride-4 patch grid (r = 8) lost 0.08 / 0.10 dB on Set12 / BSD68 crops.
// Round 6: the first iteration scores every component (it has no previous labels, and its noisy patches are the
// index's hardest), the later ones offer the previous iteration's choices within 3 previous-grid patches as well
// as the index's m = 40: 0.03 / 0.04 dB at a lower cost than m = 64 alone. The method context below keeps m = 8,
// stride 1, neither extra (deblurring shares it; not measured there).
inline constexpr int kDefaultEpllDenoiseShortlist = 40;
inline constexpr int kDefaultEpllDenoisePatchStride = 4;
inline constexpr int kDefaultEpllDenoiseFullScanIterations = 1;
inline constexpr int kDefaultEpllDenoisePreviousRadius = 3;

// The default m for a prior of `components` Gaussians: kDefaultEpllDenoiseShortlist, at most K.
inline constexpr int default_epll_denoise_shortlist(int components) {
  return components < kDefaultEpllDenoiseShortlist ? components : kDefaultEpllDenoiseShortlist;
}

struct EpllMethodContext {
  const GaussianMixture* prior = nullptr;  // the patch prior, not null
  std::filesystem::path prior_path;        // its file (a method's own data, e.g. index trees, lies beside it)
  EpllTask task = EpllTask::kDenoise;      // denoising or deblurring
  std::filesystem::path index_path;        // indexed methods: index file; empty = default_epll_index_path(prior_path)
  EpllIndexSearch search;                  // indexed methods: search options (pairwise is set by the method)
  int shortlist = 8;                       // indexed-shortlist: m index candidates per patch rescored exactly
  int rescore_rank = kDefaultEpllRescoreRank;  // indexed-shortlist: flat-tail rescoring with r exact directions
                                               // (score_epll_component_flat_tail.h); 0 = exact rescoring
  int zstep_rank = 0;      // indexed methods, denoising: flat-tail Wiener z-step with r exact directions; 0 = full
  int patch_stride_y = 1;  // indexed methods, denoising: patch sub-sampling strides (rows, columns) of
  int patch_stride_x = 1;  // IndexedEpllOptions; 1, 1 = every patch
  int full_scan_iterations = 0;    // indexed-shortlist, denoising: first iterations scored over every component
  int previous_label_radius = -1;  // indexed-shortlist, denoising: previous choices offered (−1 = off)
};

// Denoises `noisy` (σ on the prior's scale) with the method's selection; fills diagnostics when not null.
using EpllDenoiser = std::function<Eigen::MatrixXf(const Eigen::MatrixXf& noisy, float sigma,
                                                   const EpllOptions& options, EpllDiagnostics* diagnostics)>;

// One named method.
struct EpllMethod {
  std::string name;         // as given to --method / --methods
  std::string description;  // one line for --help and reports
  // Builds the selector for a context; an empty function (or an empty result) means exact selection. Throws
  // mrf3d::Error (naming the file) if the method's data cannot be loaded.
  std::function<EpllComponentSelector(const EpllMethodContext&)> make_selector;
  // Optional: the method's own denoiser (used instead of epll_denoise + make_selector). Throws as make_selector.
  std::function<EpllDenoiser(const EpllMethodContext&)> make_denoiser;
};

// Every method, "exact" first.
const std::vector<EpllMethod>& epll_methods();

// The method called `name`. Throws mrf3d::UsageError listing the known names if there is none.
const EpllMethod& find_epll_method(const std::string& name);

// The names of every method, comma-separated, each with its description ("name: description; …") for --help.
std::string describe_epll_methods();

// The selector of method `name` for a context (empty = exact). Throws as find_epll_method and make_selector.
EpllComponentSelector make_epll_selector(const std::string& name, const EpllMethodContext& context);

// The denoiser of method `name`: its own make_denoiser, else epll_denoise with its selector (options'
// select_components is replaced). The prior must outlive the result. Throws as make_epll_selector.
EpllDenoiser make_epll_denoiser(const std::string& name, const EpllMethodContext& context);

}  // namespace mrf3d

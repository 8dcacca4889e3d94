#pragma once
// The named EPLL methods — ways of choosing the dominant Gaussian of every patch in the z-step (seed eq. 5.9) —
// shared by mrf3d deblur, mrf3d eval restore and mrf3d-bench restore. Each entry can supply an
// EpllComponentSelector (epll_denoise.h); an empty selector is the exact brute-force scan over all K components.
// A new method (e.g. the per-β tree index of seed §5.3–5.4) is one more entry in epll_methods().
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

// Which restoration the selector is for (an index may be trained separately per task).
enum class EpllTask { kDenoise, kDeblur };

// What a method may use to build its selector.
struct EpllMethodContext {
  const GaussianMixture* prior = nullptr;  // the patch prior, not null
  std::filesystem::path prior_path;        // its file (a method's own data, e.g. index trees, lies beside it)
  EpllTask task = EpllTask::kDenoise;      // denoising or deblurring
};

// One named method.
struct EpllMethod {
  std::string name;         // as given to --method / --methods
  std::string description;  // one line for --help and reports
  // Builds the selector for a context; an empty function (or an empty result) means exact selection. Throws
  // mrf3d::Error (naming the file) if the method's data cannot be loaded.
  std::function<EpllComponentSelector(const EpllMethodContext&)> make_selector;
};

// Every method, "exact" first.
const std::vector<EpllMethod>& epll_methods();

// The method called `name`. Throws mrf3d::UsageError listing the known names if there is none.
const EpllMethod& find_epll_method(const std::string& name);

// The selector of method `name` for a context (empty = exact). Throws as find_epll_method and make_selector.
EpllComponentSelector make_epll_selector(const std::string& name, const EpllMethodContext& context);

}  // namespace mrf3d

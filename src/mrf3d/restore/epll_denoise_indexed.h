#pragma once
// Indexed EPLL denoising (seed ch. 5): the half-quadratic loop of epll_denoise.h with the brute-force dominant-
// Gaussian search (eq. 5.9, K Mahalanobis products per patch) replaced by an EpllComponentIndex search (tree
// routing + Potts cost-volume filtering), and the z-step organised by component over the whole image
// (epll_z_step_by_component.h). Same β schedule, λ and x-step as exact EPLL. With a shortlist (m > 1) the index
// proposes m components per patch and the exact score of eq. 5.9 picks among them (cost ≈ m/K of the exact scan).
#include <Eigen/Core>

#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_stage_cache.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

struct IndexedEpllOptions {
  EpllIndexSearch search;           // index search (pairwise term on/off, filter radius, …)
  double wiener_tolerance = 1e-3;   // Wiener directions with gain λ/(λ + 1/β) below this are dropped (0 = none)
  int shortlist = 1;                // m: the index's m best components per patch are scored exactly (eq. 5.9) and
                                    // the best kept (rescore_epll_shortlist.h); 1 = the index's top choice alone
  int rescore_rank = 0;             // shortlist > 1: r exact eigen-directions per component in the rescoring, the
                                    // rest flat (score_epll_component_flat_tail.h); 0 (or ≥ d) = exact eq. 5.9
  int zstep_rank = 0;               // Wiener z-step with r exact eigen-directions per component and the rest flat
                                    // (prepare_wiener_bank's flat tail); 0 (or ≥ d) = the full filter
  int patch_stride_y = 1;           // patch sub-sampling (FEPLL): each iteration works on the patches of a grid of
  int patch_stride_x = 1;           // these strides (rows, columns) plus the last row / column of origins, its
                                    // offset cycling between iterations (make_patch_grid.h); the Potts filter runs
                                    // on that grid and the x-step averages the patches used (epll_x_step on a
                                    // grid); 1, 1 = every patch
  int full_scan_iterations = 0;     // shortlist > 1: the first n iterations score every component (no index; with
                                    // rescore_rank, select_epll_components_flat_tail), as they have no previous
                                    // labels to offer and their noisy patches are the index's hardest
  int previous_label_radius = -1;   // shortlist > 1: also offer the components the previous iteration chose at the
                                    // (2r+1)² previous-grid patches around each patch, ahead of the index's cost-0
                                    // fillers (extend_shortlist_with_previous_labels.h); −1 = off
  EpllStageCache* cache = nullptr;  // per-β factors shared across calls (built for gmm); nullptr = prepared here
};

// Inputs: as epll_denoise, plus the index (bound to gmm) and its options. options.select_components is ignored
// (the index selects); on_z_step, keep_components and on_iteration work as in epll_denoise (with patch strides > 1
// the components are those of the iteration's grid, in its patch order).
// Outputs: the denoised image; diagnostics (selection_seconds = index search alone; precompute_seconds = Wiener
// factors).
// Throws mrf3d::Error as epll_denoise, or if the index is empty or was built for another K / d, or if the shortlist
// is not in [1, K] or rescore_rank, zstep_rank or full_scan_iterations < 0 or a patch stride < 1.
Eigen::MatrixXf epll_denoise_indexed(const Eigen::MatrixXf& noisy, float sigma, const GaussianMixture& gmm,
                                     const EpllComponentIndex& index, const EpllOptions& options = {},
                                     const IndexedEpllOptions& indexed = {}, EpllDiagnostics* diagnostics = nullptr);

}  // namespace mrf3d

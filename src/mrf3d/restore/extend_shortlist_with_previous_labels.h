#pragma once
// A second candidate source for the indexed EPLL shortlist: the components the previous half-quadratic iteration
// chose near each patch. The dominant Gaussian of a patch changes little from one β to the next, so those labels
// are better fillers than the index's cost-0 ones (the lowest component ids listed nowhere near the patch).

#include <cstdint>
#include <vector>

#include "mrf3d/restore/make_patch_grid.h"

namespace mrf3d {

// Inputs: candidates / costs, N·m each (EpllComponentIndex::search's top-m output with its costs, patch-major over
//         grid, best first); m; grid (this iteration's patches, N = grid.size()); previous_grid and previous_chosen
//         (the last iteration's grid and its chosen component per patch); radius r ≥ 0; K components.
// Output: candidates rewritten in place: per patch its listed labels (cost < 0) first, then the labels chosen at
//         the (2r+1)² previous-grid patches around the nearest previous origin (nearest first, duplicates
//         dropped), then the index's remaining candidates, truncated to m. Deterministic; r = 0 keeps only the
//         nearest previous patch's label.
// Throws mrf3d::Error on a size mismatch, r < 0 or a label outside [0, K).
void extend_shortlist_with_previous_labels(std::vector<std::int32_t>& candidates, const std::vector<float>& costs,
                                           int m, const PatchGrid& grid, const PatchGrid& previous_grid,
                                           const std::vector<std::int32_t>& previous_chosen, int radius,
                                           int components);

}  // namespace mrf3d

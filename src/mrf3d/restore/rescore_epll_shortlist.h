#pragma once
// The indexed EPLL shortlist: every patch comes with m candidate components (the m best labels of the index search,
// EpllComponentIndex::search with top = m); each candidate is scored exactly with the dominant-Gaussian score of
// seed eq. 5.9 (score_epll_component.h, the code of the exact brute-force search) and the best one is kept. Work is
// batched like epll_z_step_by_component: the N·m (patch, candidate) pairs are counting-sorted by component and each
// component's pairs are scored in blocks of 256 by one matrix product, so the cost is about m/K of the exact scan.
// With m = K candidates listing every component the choice is the exact k*; with m = 1 it is the index's own.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"

namespace mrf3d {

// Inputs:
//   patches     N×d DC-removed patches, one per row (extract_grid_patches)
//   candidates  N·top component ids, patch-major (patch i owns [i·top, i·top + top)), each in [0, K) or −1 for
//               "no candidate" (skipped); every patch needs at least one candidate
//   top         m ≥ 1
//   stage       prepare_epll_stage for the current β (whiten and log_norm; wiener not needed)
// Output: chosen (N values): the candidate of highest score; ties → the lowest component id, as the exact scan.
// Parallel over blocks (TBB); the result does not depend on the thread count.
// Throws mrf3d::Error on a size mismatch, a candidate out of range or a patch without candidates.
void rescore_epll_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top,
                            const EpllStage& stage, std::vector<std::int32_t>& chosen);

// The same choice with the flat-tail score (score_epll_component_flat_tail.h: r exact eigen-directions per
// component, the rest at their mean eigenvalue; cost ≈ m·r·d per patch instead of m·d²). An approximation of the
// exact rescoring; with r ≥ d − 1 on a DC-null prior (or r = d) it scores as the exact one up to float rounding.
// Tiles of 64 neighbouring patches, their pairs grouped by component and scored in place by the pointer kernel
// of score_epll_component_flat_tail.h (`kernel`: its AVX2 or portable code; the two may choose differently only
// where two scores tie up to float rounding).
void rescore_epll_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top,
                            const EpllFlatTailStage& stage, std::vector<std::int32_t>& chosen,
                            SimdKernel kernel = SimdKernel::kAuto);

// The flat-tail choice over all K components (no shortlist): FEPLL's brute-force selection, for the iterations in
// which indexed EPLL has no previous labels to offer (IndexedEpllOptions::full_scan_iterations). Tiles of 64
// patches, every component's head applied to the whole tile by the same pointer kernel; equal to the function
// above with every component listed for every patch. Output: chosen (N values), ties → the lowest component id.
// Throws mrf3d::Error on a malformed stage or patches of another dimension.
void select_epll_components_flat_tail(const RowMatrixXf& patches, const EpllFlatTailStage& stage,
                                      std::vector<std::int32_t>& chosen, SimdKernel kernel = SimdKernel::kAuto);

}  // namespace mrf3d

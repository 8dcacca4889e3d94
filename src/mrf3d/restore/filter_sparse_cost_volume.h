#pragma once
// Cost-volume filtering (potts_cost_volume_filter.h) for a sparse cost volume: each pixel lists a few labels with a
// cost; every other label costs 0 there. This is the EPLL index's unary term −φ (seed eq. 5.13), where a leaf holds
// only the handful of components seen in it, so a dense L-slice volume (K = 200) would be almost all zeros.
//
// Same result as filter_cost_volume on the densified volume, computed tile by tile: the guided filter is linear in
// its input and reaches 2r pixels (two nested (2r+1)² box means), so in a tile only the labels listed somewhere in
// the tile dilated by 2r can have a non-zero filtered cost; each such label is filtered on that dilated window only
// (integral images, O(1) per pixel, the guide's statistics taken from the whole image as the dense filter does).
// A label listed nowhere near a pixel has filtered cost 0 there: if no listed label's filtered cost is below 0, the
// pixel takes the lowest unlisted label with cost 0, as the dense filter's lowest-label tie rule would (up to the
// float rounding of the dense running sums, which leave ±1e-16-sized values instead of exact zeros).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/restore/potts_cost_volume_filter.h"

namespace mrf3d {

// Per-pixel sparse costs in CSR form over the H×W pixels in row-major order (pixel (y, x) at y·W + x).
struct SparseCostVolume {
  int num_labels = 0;                 // L: labels are 0 … L−1
  std::vector<std::int32_t> offsets;  // H·W + 1 offsets: pixel i owns entries [offsets[i], offsets[i+1])
  std::vector<std::int32_t> labels;   // label of each entry (distinct within a pixel)
  std::vector<float> costs;           // cost of each entry (lower is better), finite
};

// Inputs:
//   guide    H×W grey guide, finite
//   costs    sparse volume over the guide's pixels (see SparseCostVolume)
//   options  guided-filter radius and ε (as filter_cost_volume)
//   tile     side of the square tiles processed independently (≥ 1; 32 is a good size)
//   max_tile_labels  0: exact (every label listed near the tile). M > 0: an approximation — only the M labels of
//            largest total −cost (sum over the dilated tile's entries; ties → lower label) are filtered in a tile,
//            the others are not candidates there (the fallback unlisted label still is)
// Output: per pixel the label of least filtered cost (ties → lowest label) and that cost. Tiles run in parallel
// (TBB); the result does not depend on the thread count. With radius ≤ 2 and max_tile_labels = 0 the tiles are not
// used: each pixel sums its (4r+1)² neighbours' listed entries with the guided filter's explicit weights (the same
// linear map, its weights from separable box sums of the window grid, 4 pixels of a row sharing one pass over
// their neighbours' entries: O((4r+1)² + entries) per pixel instead of a filter pass per label present near a
// tile; equal up to float rounding).
// Throws mrf3d::Error on a malformed volume (offset count, decreasing offsets, label out of range, non-finite
// cost), invalid options, tile < 1 or max_tile_labels < 0.
CostVolumeLabels filter_sparse_cost_volume(const Eigen::Ref<const RowMatrixXf>& guide, const SparseCostVolume& costs,
                                           const CostVolumeFilterOptions& options = {}, int tile = 32,
                                           int max_tile_labels = 0);

// The m best labels of every pixel (the indexed EPLL shortlist), same filtering as filter_sparse_cost_volume.
struct CostVolumeTopLabels {
  int top = 0;                       // m labels per pixel
  std::vector<std::int32_t> labels;  // H·W·m, pixel-major (pixel i owns [i·m, i·m + m)), best first; −1 = none
  std::vector<float> costs;          // filtered cost of each label (ascending within a pixel); +inf where none
};

// Inputs: as filter_sparse_cost_volume, plus top = m ≥ 1 (at most L).
// Output: per pixel the m labels of least filtered cost in the order (cost, label) — ties go to the lower label —
// counting the labels listed nowhere near the pixel at cost 0, so that with m = L and max_tile_labels = 0 every
// label appears once. With max_tile_labels > 0 the labels present near a tile but not filtered there are not
// candidates; a pixel with fewer than m candidates gets −1 / +inf entries at the end. top = 1 gives exactly
// filter_sparse_cost_volume's labels and costs. Throws as filter_sparse_cost_volume, and on top < 1 or top > L.
CostVolumeTopLabels filter_sparse_cost_volume_top(const Eigen::Ref<const RowMatrixXf>& guide,
                                                  const SparseCostVolume& costs, const CostVolumeFilterOptions& options,
                                                  int tile, int max_tile_labels, int top);

}  // namespace mrf3d

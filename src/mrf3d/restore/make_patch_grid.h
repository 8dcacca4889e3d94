#pragma once
// The set of patch origins one EPLL iteration works on: every position (the reference), or a strided sub-grid
// (FEPLL's patch sub-sampling, Parameswaran et al. 2019) whose offset changes between iterations.
//
// A grid is the product of row origins ys and column origins xs (each ascending, in [0, n − p]); patch index
// ix·|ys| + iy (column-major over the grid, as epll_steps.h's full grid), so a grid of |ys| rows is an image for
// the Potts filter of EpllComponentIndex::search. The strided grid always holds 0 and n − p, so every pixel lies
// in at least one patch.
#include <vector>

namespace mrf3d {

struct PatchGrid {
  std::vector<int> ys;  // row origins y0, ascending
  std::vector<int> xs;  // column origins x0, ascending
  long long size() const noexcept { return static_cast<long long>(ys.size()) * static_cast<long long>(xs.size()); }
};

// Origins offset, offset + stride, … below n − p + 1, plus 0 (when offset > 0) and n − p (when not reached).
// Inputs: image side n ≥ p ≥ 1, stride ≥ 1, offset in [0, stride). stride = 1: every origin 0 … n − p.
// Throws mrf3d::Error on arguments out of range.
std::vector<int> make_patch_origins(int n, int p, int stride, int offset);

// The grid of an H×W image with strides (rows, columns) and offsets; strides 1 = every patch.
// Throws as make_patch_origins.
PatchGrid make_patch_grid(int height, int width, int p, int stride_y = 1, int stride_x = 1, int offset_y = 0,
                          int offset_x = 0);

// Offsets of iteration t for strides (sy, sx): a fixed cycle through all sy·sx offsets, the column offset shifted
// by one per row cycle so that consecutive iterations differ in both axes where they can (s = 2: (0,0), (1,1),
// (0,1), (1,0)). Deterministic; no random draw.
void patch_grid_offsets(int iteration, int stride_y, int stride_x, int& offset_y, int& offset_x);

// How many grid origins cover each pixel along one axis: out[v] = #{o ∈ origins : o ≤ v < o + p}, size n.
std::vector<int> patch_cover_counts(const std::vector<int>& origins, int n, int p);

}  // namespace mrf3d

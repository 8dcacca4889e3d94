#include "mrf3d/restore/extend_shortlist_with_previous_labels.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdlib>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

// For each origin of `to`, the index of the nearest origin of `from` (both ascending; ties → the lower one).
std::vector<int> nearest_origins(const std::vector<int>& to, const std::vector<int>& from) {
  std::vector<int> out(to.size());
  std::size_t j = 0;
  for (std::size_t i = 0; i < to.size(); ++i) {
    while (j + 1 < from.size() && std::abs(from[j + 1] - to[i]) < std::abs(from[j] - to[i])) ++j;
    out[i] = static_cast<int>(j);
  }
  return out;
}

}  // namespace

void extend_shortlist_with_previous_labels(std::vector<std::int32_t>& candidates, const std::vector<float>& costs,
                                           int m, const PatchGrid& grid, const PatchGrid& previous_grid,
                                           const std::vector<std::int32_t>& previous_chosen, int radius,
                                           int components) {
  const auto n = static_cast<std::size_t>(grid.size());
  if (m < 1 || candidates.size() != n * static_cast<std::size_t>(m) || costs.size() != candidates.size())
    throw Error("shortlist extension: candidates / costs do not hold m = " + std::to_string(m) + " per patch");
  if (previous_chosen.size() != static_cast<std::size_t>(previous_grid.size()) || previous_chosen.empty())
    throw Error("shortlist extension: previous labels do not match the previous grid");
  if (radius < 0) throw Error("shortlist extension: radius must be >= 0, got " + std::to_string(radius));
  for (std::int32_t k : previous_chosen)
    if (k < 0 || k >= components) throw Error("shortlist extension: previous label out of range");
  const std::vector<int> near_y = nearest_origins(grid.ys, previous_grid.ys);
  const std::vector<int> near_x = nearest_origins(grid.xs, previous_grid.xs);
  // Neighbourhood offsets, nearest first (then row-major), so the closest previous labels survive a small m.
  std::vector<std::pair<int, int>> offsets;
  for (int dx = -radius; dx <= radius; ++dx)
    for (int dy = -radius; dy <= radius; ++dy) offsets.emplace_back(dy, dx);
  std::stable_sort(offsets.begin(), offsets.end(), [](const auto& a, const auto& b) {
    return std::abs(a.first) + std::abs(a.second) < std::abs(b.first) + std::abs(b.second);
  });
  const int rows = static_cast<int>(grid.ys.size());
  const int prev_rows = static_cast<int>(previous_grid.ys.size());
  const int prev_cols = static_cast<int>(previous_grid.xs.size());
  const auto mm = static_cast<std::size_t>(m);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 512), [&](const tbb::blocked_range<std::size_t>& r) {
    // Stamp per component: the patch that last took it (no clearing between patches).
    std::vector<std::size_t> stamp(static_cast<std::size_t>(components), ~std::size_t{0});
    std::vector<std::int32_t> merged(mm);
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      std::int32_t* c = candidates.data() + i * mm;
      const float* f = costs.data() + i * mm;
      std::size_t filled = 0;
      for (; filled < mm && f[filled] < 0 && c[filled] >= 0; ++filled) {
        merged[filled] = c[filled];
        stamp[static_cast<std::size_t>(c[filled])] = i;
      }
      const std::size_t listed = filled;
      const int iy = static_cast<int>(i % static_cast<std::size_t>(rows));
      const int ix = static_cast<int>(i / static_cast<std::size_t>(rows));
      const int py = near_y[static_cast<std::size_t>(iy)], px = near_x[static_cast<std::size_t>(ix)];
      for (std::size_t o = 0; o < offsets.size() && filled < mm; ++o) {
        const int y = py + offsets[o].first, x = px + offsets[o].second;
        if (y < 0 || y >= prev_rows || x < 0 || x >= prev_cols) continue;
        const std::int32_t k = previous_chosen[static_cast<std::size_t>(x) * prev_rows + static_cast<std::size_t>(y)];
        if (stamp[static_cast<std::size_t>(k)] == i) continue;
        stamp[static_cast<std::size_t>(k)] = i;
        merged[filled++] = k;
      }
      for (std::size_t j = listed; j < mm && filled < mm; ++j) {
        const std::int32_t k = c[j];
        if (k < 0 || stamp[static_cast<std::size_t>(k)] == i) continue;
        stamp[static_cast<std::size_t>(k)] = i;
        merged[filled++] = k;
      }
      for (std::size_t j = filled; j < mm; ++j) merged[j] = -1;  // only where the index itself gave −1 entries
      std::copy(merged.begin(), merged.end(), c);
    }
  });
}

}  // namespace mrf3d

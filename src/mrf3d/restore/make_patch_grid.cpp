#include "mrf3d/restore/make_patch_grid.h"

#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

std::vector<int> make_patch_origins(int n, int p, int stride, int offset) {
  if (p < 1 || n < p)
    throw Error("patch grid: side " + std::to_string(n) + " is smaller than a patch of " + std::to_string(p));
  if (stride < 1 || offset < 0 || offset >= stride)
    throw Error("patch grid: need stride >= 1 and 0 <= offset < stride, got stride " + std::to_string(stride) +
                " offset " + std::to_string(offset));
  const int last = n - p;
  std::vector<int> o;
  o.reserve(static_cast<std::size_t>(last / stride + 3));
  if (offset > 0) o.push_back(0);
  for (int v = offset; v <= last; v += stride)
    if (o.empty() || v > o.back()) o.push_back(v);
  if (o.back() != last) o.push_back(last);
  return o;
}

PatchGrid make_patch_grid(int height, int width, int p, int stride_y, int stride_x, int offset_y, int offset_x) {
  return PatchGrid{make_patch_origins(height, p, stride_y, offset_y), make_patch_origins(width, p, stride_x, offset_x)};
}

void patch_grid_offsets(int iteration, int stride_y, int stride_x, int& offset_y, int& offset_x) {
  const int t = iteration < 0 ? 0 : iteration;
  offset_y = stride_y > 1 ? t % stride_y : 0;
  offset_x = stride_x > 1 ? (t + (stride_y > 1 ? t / stride_y : 0)) % stride_x : 0;
}

std::vector<int> patch_cover_counts(const std::vector<int>& origins, int n, int p) {
  std::vector<int> count(static_cast<std::size_t>(n > 0 ? n : 0), 0);
  for (int o : origins)
    for (int v = o; v < o + p && v < n; ++v)
      if (v >= 0) ++count[static_cast<std::size_t>(v)];
  return count;
}

}  // namespace mrf3d

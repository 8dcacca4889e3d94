#include "mrf3d/restore/box_filter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

RowMatrixXf box_filter(const Eigen::Ref<const RowMatrixXf>& image, int radius) {
  if (radius < 0) throw Error("box_filter: radius " + std::to_string(radius) + " is negative");
  if (image.size() == 0) throw Error("box_filter: the image is empty");
  const int h = static_cast<int>(image.rows());
  const int w = static_cast<int>(image.cols());
  RowMatrixXf out(h, w);
  if (radius == 0) {
    out = image;
    return out;
  }
  const int r = radius;
  // Each task owns a band of output rows and its own sliding column sums (initialised from the band's first
  // window), so bands are independent and the result does not depend on the split.
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 32), [&](const tbb::blocked_range<int>& band) {
    std::vector<double> col(static_cast<std::size_t>(w), 0.0);
    std::vector<double> rowsum(static_cast<std::size_t>(w) + 1, 0.0);
    std::vector<double> inv_cols(static_cast<std::size_t>(w));
    for (int x = 0; x < w; ++x) inv_cols[x] = 1.0 / (std::min(w - 1, x + r) - std::max(0, x - r) + 1);
    const int y0 = band.begin();
    // Rows y0−r−1 … y0+r−1: the first step below adds row y0+r and subtracts row y0−r−1.
    for (int yy = std::max(0, y0 - r - 1); yy <= std::min(h - 1, y0 + r - 1); ++yy) {
      const float* src = image.row(yy).data();
      for (int x = 0; x < w; ++x) col[x] += src[x];
    }
    for (int y = y0; y < band.end(); ++y) {
      const int add = y + r;
      const int sub = y - r - 1;
      if (add < h) {
        const float* src = image.row(add).data();
        for (int x = 0; x < w; ++x) col[x] += src[x];
      }
      if (sub >= 0) {
        const float* src = image.row(sub).data();
        for (int x = 0; x < w; ++x) col[x] -= src[x];
      }
      const double inv_rows = 1.0 / (std::min(h - 1, y + r) - std::max(0, y - r) + 1);
      // Prefix sums along the row make each window sum one subtraction; exact enough in double.
      rowsum[0] = 0.0;
      for (int x = 0; x < w; ++x) rowsum[x + 1] = rowsum[x] + col[x];
      float* dst = out.row(y).data();
      for (int x = 0; x < w; ++x) {
        const int lo = std::max(0, x - r);
        const int hi = std::min(w - 1, x + r);
        dst[x] = static_cast<float>((rowsum[hi + 1] - rowsum[lo]) * inv_rows * inv_cols[x]);
      }
    }
  });
  return out;
}

}  // namespace mrf3d

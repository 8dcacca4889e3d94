#pragma once
// Box (mean) filter over a (2r+1)×(2r+1) window, O(1) per pixel by running sums, for the guided filter and the
// cost-volume filter. Border handling as in He et al.: a window is clipped to the image and the sum is divided by
// the number of pixels inside the clipped window (no padding).
#include <Eigen/Core>

namespace mrf3d {

// A grey float image, row-major (rows = height, cols = width), the layout of every filter in restore/.
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Inputs:
//   image   H×W values, any finite floats (a Map of a cost slice binds without a copy)
//   radius  window half-size r ≥ 0; r = 0 returns a copy
// Output: H×W, out(y, x) = mean of image over rows [y−r, y+r] ∩ [0, H) and columns [x−r, x+r] ∩ [0, W).
// Sums are accumulated in double (a sliding column sum, then a sliding row sum), so the result matches an explicit
// window sum to float rounding whatever the image size. Rows are split across TBB tasks.
// Throws mrf3d::Error if radius < 0 or the image is empty.
RowMatrixXf box_filter(const Eigen::Ref<const RowMatrixXf>& image, int radius);

}  // namespace mrf3d

#pragma once
// The guided filter (He, Sun & Tang, ECCV 2010 / TPAMI 2013) with a grey guide: in each (2r+1)² window ω_k the
// output is a linear function of the guide, q = a_k I + b_k, with
//   a_k = cov_ω(I, p) / (var_ω(I) + ε),  b_k = mean_ω(p) − a_k mean_ω(I),
// and q_i = mean_{k: i∈ω_k}(a_k) I_i + mean_{k: i∈ω_k}(b_k). Every mean is a box filter (box_filter.h: windows
// clipped at the border, divided by the clipped pixel count), so the cost is O(1) per pixel whatever r.
// Edges of the guide stop the smoothing of p: this is the cost-volume filter's approximation of a Potts pairwise
// term weighted by guide similarity (potts_cost_volume_filter.h).
#include <Eigen/Core>

#include "mrf3d/restore/box_filter.h"

namespace mrf3d {

// A guided filter bound to one guide: its statistics (mean, 1/(var + ε)) are computed once by the constructor and
// reused by every filter() call, so filtering the L slices of a cost volume costs four box filters per slice.
// filter() is const and thread-safe: distinct slices may be filtered concurrently.
class GuidedFilter {
 public:
  // Inputs:
  //   guide    H×W grey guide, finite (intensities in [0, 1] make ε comparable with He et al.'s values)
  //   radius   window half-size r ≥ 0
  //   epsilon  regularisation ε > 0 (larger: smoother, less edge-aware)
  // Throws mrf3d::Error if the guide is empty or not finite, r < 0, or ε is not a positive finite number.
  GuidedFilter(const Eigen::Ref<const RowMatrixXf>& guide, int radius, float epsilon);

  // Inputs: input p, H×W like the guide, finite. Output q, H×W (may not alias input).
  // Throws mrf3d::Error if the size differs from the guide's (naming both) or p is not finite.
  void filter(const Eigen::Ref<const RowMatrixXf>& input, Eigen::Ref<RowMatrixXf> output) const;
  RowMatrixXf filter(const Eigen::Ref<const RowMatrixXf>& input) const;

  int rows() const noexcept { return static_cast<int>(guide_.rows()); }  // H
  int cols() const noexcept { return static_cast<int>(guide_.cols()); }  // W
  int radius() const noexcept { return radius_; }                        // r
  float epsilon() const noexcept { return epsilon_; }                    // ε

 private:
  RowMatrixXf guide_;       // I
  RowMatrixXf mean_guide_;  // mean_ω(I)
  RowMatrixXf inv_var_;     // 1 / (var_ω(I) + ε)
  int radius_ = 0;          // r
  float epsilon_ = 0.0f;    // ε
};

// One-shot form: GuidedFilter(guide, radius, epsilon).filter(input). Same inputs, output and errors.
RowMatrixXf guided_filter(const Eigen::Ref<const RowMatrixXf>& guide, const Eigen::Ref<const RowMatrixXf>& input,
                          int radius, float epsilon);

}  // namespace mrf3d

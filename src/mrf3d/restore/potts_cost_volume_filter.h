#pragma once
// Fast cost-volume filtering (Rhemann, Hosni, Bleyer, Rother & Gelautz, CVPR 2011; Hosni et al. TPAMI 2013):
// the approximate inference the seed uses (§5.3.3) for its grid MRF
//   Ψ(k) = Σ_i −φ_{i,k_i} + λ Σ_(i,j) [k_i ≠ k_j] (1 − |I_i − I_j|)                       (seed eq. 5.14/5.15)
// Every label's cost slice is smoothed by a guided filter whose guide is the image I (for EPLL: the patches' mean
// intensities), then each pixel takes the label of least filtered cost (winner-take-all). The guided filter averages
// a slice over neighbours with weights that fall where the guide changes, which is what the Potts term with the
// intensity-dependent penalty 1 − |I_i − I_j| asks for; r and ε play the part of λ (larger: stronger smoothing).
#include <Eigen/Core>
#include <cstdint>

#include "mrf3d/restore/box_filter.h"

namespace mrf3d {

// Label image: rows = height, cols = width, row-major like RowMatrixXf.
using RowMatrixXi = Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct CostVolumeFilterOptions {
  int radius = 2;         // guided-filter window half-size r ≥ 0 (0: no smoothing, plain per-pixel argmin)
  float epsilon = 1e-2f;  // guided-filter ε > 0, in squared guide units
};

struct CostVolumeLabels {
  RowMatrixXi labels;  // H×W winning label per pixel, in [0, L)
  RowMatrixXf cost;    // H×W filtered cost of the winning label
};

// Inputs:
//   guide    H×W grey guide, finite
//   costs    L×(H·W): row l is label l's cost slice, an H×W image stored row-major (pixel (y, x) at y·W + x);
//            lower is better (for EPLL, −φ of seed eq. 5.15), finite
//   options  guided-filter radius and ε
// Output: per pixel the label minimising the guided-filtered cost; ties go to the lowest label. Labels are filtered
// in parallel (TBB); the result does not depend on the thread count.
// Throws mrf3d::Error if costs has no rows, its column count is not H·W (naming both), a value is not finite, or
// the options are invalid (as for GuidedFilter).
CostVolumeLabels filter_cost_volume(const Eigen::Ref<const RowMatrixXf>& guide,
                                    const Eigen::Ref<const RowMatrixXf>& costs,
                                    const CostVolumeFilterOptions& options = {});

}  // namespace mrf3d

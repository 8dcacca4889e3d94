#include "mrf3d/restore/potts_cost_volume_filter.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <limits>
#include <string>

#include "mrf3d/restore/guided_filter.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// The best (cost, label) per pixel over the labels one task has seen.
struct Winner {
  RowMatrixXf cost;    // H×W least filtered cost so far
  RowMatrixXi labels;  // H×W its label (lowest on ties)
};

}  // namespace

CostVolumeLabels filter_cost_volume(const Eigen::Ref<const RowMatrixXf>& guide,
                                    const Eigen::Ref<const RowMatrixXf>& costs,
                                    const CostVolumeFilterOptions& options) {
  const GuidedFilter gf(guide, options.radius, options.epsilon);
  const int h = gf.rows();
  const int w = gf.cols();
  const Eigen::Index n = static_cast<Eigen::Index>(h) * w;
  const int num_labels = static_cast<int>(costs.rows());
  if (num_labels == 0) throw Error("cost-volume filter: the cost volume has no labels");
  if (costs.cols() != n)
    throw Error("cost-volume filter: each cost slice has " + std::to_string(costs.cols()) +
                " values but the guide has " + std::to_string(n) + " pixels (" + std::to_string(w) + "x" +
                std::to_string(h) + ")");
  if (!costs.allFinite()) throw Error("cost-volume filter: the cost volume has non-finite values");

  tbb::combinable<Winner> winners([&] {
    return Winner{RowMatrixXf::Constant(h, w, std::numeric_limits<float>::infinity()),
                  RowMatrixXi::Constant(h, w, std::numeric_limits<std::int32_t>::max())};
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, num_labels, 1), [&](const tbb::blocked_range<int>& range) {
    Winner& best = winners.local();
    RowMatrixXf filtered(h, w);
    for (int l = range.begin(); l < range.end(); ++l) {
      const Eigen::Map<const RowMatrixXf, 0, Eigen::OuterStride<>> slice(costs.row(l).data(), h, w,
                                                                         Eigen::OuterStride<>(w));
      gf.filter(slice, filtered);
      const float* f = filtered.data();
      float* bc = best.cost.data();
      std::int32_t* bl = best.labels.data();
      for (Eigen::Index i = 0; i < n; ++i) {
        if (f[i] < bc[i] || (f[i] == bc[i] && l < bl[i])) {
          bc[i] = f[i];
          bl[i] = l;
        }
      }
    }
  });
  CostVolumeLabels out{RowMatrixXi::Constant(h, w, std::numeric_limits<std::int32_t>::max()),
                       RowMatrixXf::Constant(h, w, std::numeric_limits<float>::infinity())};
  winners.combine_each([&](const Winner& part) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const float c = part.cost.data()[i];
      const std::int32_t l = part.labels.data()[i];
      if (c < out.cost.data()[i] || (c == out.cost.data()[i] && l < out.labels.data()[i])) {
        out.cost.data()[i] = c;
        out.labels.data()[i] = l;
      }
    }
  });
  return out;
}

}  // namespace mrf3d

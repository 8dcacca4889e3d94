#include "mrf3d/restore/guided_filter.h"

#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

std::string size_text(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(cols) + "x" + std::to_string(rows);
}

}  // namespace

GuidedFilter::GuidedFilter(const Eigen::Ref<const RowMatrixXf>& guide, int radius, float epsilon)
    : guide_(guide), radius_(radius), epsilon_(epsilon) {
  if (guide.size() == 0) throw Error("guided filter: the guide image is empty");
  if (!guide.allFinite()) throw Error("guided filter: the guide image has non-finite values");
  if (radius < 0) throw Error("guided filter: radius " + std::to_string(radius) + " is negative");
  if (!(epsilon > 0.0f) || !std::isfinite(epsilon))
    throw Error("guided filter: epsilon " + std::to_string(epsilon) + " is not a positive finite number");
  mean_guide_ = box_filter(guide_, radius_);
  const RowMatrixXf mean_sq = box_filter(guide_.array().square().matrix(), radius_);
  // var = E[I²] − E[I]², in double to limit the cancellation; clamped at 0 against rounding.
  inv_var_.resize(guide_.rows(), guide_.cols());
  for (Eigen::Index i = 0; i < guide_.size(); ++i) {
    const double m = mean_guide_.data()[i];
    const double var = std::max(0.0, static_cast<double>(mean_sq.data()[i]) - m * m);
    inv_var_.data()[i] = static_cast<float>(1.0 / (var + epsilon_));
  }
}

void GuidedFilter::filter(const Eigen::Ref<const RowMatrixXf>& input, Eigen::Ref<RowMatrixXf> output) const {
  if (input.rows() != guide_.rows() || input.cols() != guide_.cols())
    throw Error("guided filter: input is " + size_text(input.rows(), input.cols()) + " but the guide is " +
                size_text(guide_.rows(), guide_.cols()));
  if (output.rows() != guide_.rows() || output.cols() != guide_.cols())
    throw Error("guided filter: output is " + size_text(output.rows(), output.cols()) + " but the guide is " +
                size_text(guide_.rows(), guide_.cols()));
  if (!input.allFinite()) throw Error("guided filter: the input has non-finite values");
  const RowMatrixXf mean_p = box_filter(input, radius_);
  const RowMatrixXf mean_ip = box_filter((guide_.array() * input.array()).matrix(), radius_);
  RowMatrixXf a(guide_.rows(), guide_.cols());
  RowMatrixXf b(guide_.rows(), guide_.cols());
  const Eigen::Index n = guide_.size();
  const float* mi = mean_guide_.data();
  const float* iv = inv_var_.data();
  const float* mp = mean_p.data();
  const float* mip = mean_ip.data();
  float* pa = a.data();
  float* pb = b.data();
  for (Eigen::Index i = 0; i < n; ++i) {
    const float ai = (mip[i] - mi[i] * mp[i]) * iv[i];
    pa[i] = ai;
    pb[i] = mp[i] - ai * mi[i];
  }
  const RowMatrixXf mean_a = box_filter(a, radius_);
  const RowMatrixXf mean_b = box_filter(b, radius_);
  output = (mean_a.array() * guide_.array() + mean_b.array()).matrix();
}

RowMatrixXf GuidedFilter::filter(const Eigen::Ref<const RowMatrixXf>& input) const {
  RowMatrixXf out(guide_.rows(), guide_.cols());
  filter(input, out);
  return out;
}

RowMatrixXf guided_filter(const Eigen::Ref<const RowMatrixXf>& guide, const Eigen::Ref<const RowMatrixXf>& input,
                          int radius, float epsilon) {
  return GuidedFilter(guide, radius, epsilon).filter(input);
}

}  // namespace mrf3d

// Cost-volume filtering: accuracy gain over the unary argmin, no label bleeding across guide edges, agreement with a
// slice-by-slice reference, thread-count independence, errors.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <limits>
#include <random>

#include "mrf3d/restore/guided_filter.h"
#include "mrf3d/restore/potts_cost_volume_filter.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

struct Scene {
  RowMatrixXf guide;  // H×W
  RowMatrixXi truth;  // H×W true label
  RowMatrixXf costs;  // L×(H·W)
};

// Four quadrants of distinct intensity and label; unary cost 0 for the true label, 1 otherwise, plus noise.
Scene quadrant_scene(int h, int w, int labels, float noise_sigma, std::uint64_t seed) {
  Scene s{RowMatrixXf(h, w), RowMatrixXi(h, w), RowMatrixXf(labels, h * w)};
  const float level[4] = {0.1f, 0.4f, 0.7f, 0.95f};
  const int label[4] = {0, 2, 3, labels - 1};
  Rng rng(seed);
  std::normal_distribution<float> noise(0.0f, noise_sigma);
  std::normal_distribution<float> guide_noise(0.0f, 0.01f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int q = (y < h / 2 ? 0 : 2) + (x < w / 2 ? 0 : 1);
      s.guide(y, x) = level[q] + guide_noise(rng);
      s.truth(y, x) = label[q];
      for (int l = 0; l < labels; ++l) s.costs(l, y * w + x) = (l == label[q] ? 0.0f : 1.0f) + noise(rng);
    }
  return s;
}

double accuracy(const RowMatrixXi& labels, const RowMatrixXi& truth) {
  return (labels.array() == truth.array()).cast<double>().mean();
}

RowMatrixXi unary_argmin(const RowMatrixXf& costs, int h, int w) {
  RowMatrixXi out(h, w);
  for (int i = 0; i < h * w; ++i) {
    Eigen::Index best = 0;
    costs.col(i).minCoeff(&best);
    out.data()[i] = static_cast<std::int32_t>(best);
  }
  return out;
}

TEST(PottsCostVolumeFilter, RaisesAccuracyOverUnaryArgmin) {
  const int h = 64, w = 64, labels = 6;
  const Scene s = quadrant_scene(h, w, labels, 0.8f, 1);
  const double unary = accuracy(unary_argmin(s.costs, h, w), s.truth);
  const CostVolumeLabels out = filter_cost_volume(s.guide, s.costs, {.radius = 4, .epsilon = 1e-3f});
  const double filtered = accuracy(out.labels, s.truth);
  EXPECT_LT(unary, 0.7);
  EXPECT_GT(filtered, 0.97);
  EXPECT_GT(filtered - unary, 0.3);
  // radius 0 is the plain argmin.
  EXPECT_EQ(filter_cost_volume(s.guide, s.costs, {.radius = 0, .epsilon = 1e-3f}).labels, unary_argmin(s.costs, h, w));
}

TEST(PottsCostVolumeFilter, LabelsDoNotCrossAStrongGuideEdge) {
  // Left half (guide 0.2): strong evidence for label 0. Right half (guide 0.8): weak evidence for label 1.
  const int h = 48, w = 48;
  RowMatrixXf guide(h, w), costs(2, h * w);
  Rng rng(2);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool left = x < w / 2;
      guide(y, x) = left ? 0.2f : 0.8f;
      costs(0, y * w + x) = (left ? 0.0f : 0.6f) + noise(rng);
      costs(1, y * w + x) = (left ? 1.0f : 0.4f) + noise(rng);
    }
  const auto wrong_right = [&](const CostVolumeLabels& out) {
    int n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = w / 2; x < w; ++x) n += out.labels(y, x) != 1;
    return n;
  };
  const auto wrong_left = [&](const CostVolumeLabels& out) {
    int n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w / 2; ++x) n += out.labels(y, x) != 0;
    return n;
  };
  const CostVolumeLabels guided = filter_cost_volume(guide, costs, {.radius = 5, .epsilon = 1e-3f});
  EXPECT_EQ(wrong_right(guided), 0);
  EXPECT_EQ(wrong_left(guided), 0);
  // The same radius with a huge ε is a plain (box-of-box) smoothing: label 0 then bleeds into the right half,
  // which is what the guide prevents.
  const CostVolumeLabels blind = filter_cost_volume(guide, costs, {.radius = 5, .epsilon = 1e4f});
  EXPECT_GE(wrong_right(blind), 2 * h);
}

TEST(PottsCostVolumeFilter, EqualsSliceBySliceReferenceAndIsThreadIndependent) {
  const int h = 21, w = 30, labels = 9;
  const Scene s = quadrant_scene(h, w, labels, 0.5f, 3);
  const CostVolumeFilterOptions options{.radius = 2, .epsilon = 1e-2f};
  const CostVolumeLabels out = filter_cost_volume(s.guide, s.costs, options);
  const GuidedFilter gf(s.guide, options.radius, options.epsilon);
  RowMatrixXf best = RowMatrixXf::Constant(h, w, std::numeric_limits<float>::infinity());
  RowMatrixXi arg = RowMatrixXi::Zero(h, w);
  for (int l = 0; l < labels; ++l) {
    const RowMatrixXf slice = Eigen::Map<const RowMatrixXf>(s.costs.row(l).data(), h, w);
    const RowMatrixXf f = gf.filter(slice);
    for (int i = 0; i < h * w; ++i)
      if (f.data()[i] < best.data()[i]) {
        best.data()[i] = f.data()[i];
        arg.data()[i] = l;
      }
  }
  EXPECT_EQ(out.labels, arg);
  EXPECT_EQ(out.cost, best);
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const CostVolumeLabels serial = filter_cost_volume(s.guide, s.costs, options);
  EXPECT_EQ(serial.labels, out.labels);
  EXPECT_EQ(serial.cost, out.cost);
}

TEST(PottsCostVolumeFilter, TiesGoToTheLowestLabel) {
  const RowMatrixXf guide = RowMatrixXf::Constant(5, 6, 0.5f);
  const RowMatrixXf costs = RowMatrixXf::Constant(3, 30, 1.0f);
  const CostVolumeLabels out = filter_cost_volume(guide, costs);
  EXPECT_TRUE((out.labels.array() == 0).all());
}

TEST(PottsCostVolumeFilter, RejectsBadInput) {
  const RowMatrixXf guide = RowMatrixXf::Constant(5, 6, 0.5f);
  EXPECT_THROW(filter_cost_volume(guide, RowMatrixXf(0, 30)), Error);
  EXPECT_THROW(filter_cost_volume(guide, RowMatrixXf::Zero(3, 29)), Error);
  RowMatrixXf nan_costs = RowMatrixXf::Zero(3, 30);
  nan_costs(1, 7) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(filter_cost_volume(guide, nan_costs), Error);
  EXPECT_THROW(filter_cost_volume(guide, RowMatrixXf::Zero(3, 30), {.radius = -1}), Error);
  EXPECT_THROW(filter_cost_volume(guide, RowMatrixXf::Zero(3, 30), {.radius = 2, .epsilon = -1.0f}), Error);
}

}  // namespace
}  // namespace mrf3d

// Box filter and guided filter against brute-force window sums, edge preservation, slice reuse, errors.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "mrf3d/restore/box_filter.h"
#include "mrf3d/restore/guided_filter.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

using MatD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

RowMatrixXf random_image(int h, int w, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  RowMatrixXf m(h, w);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

// Explicit clipped-window mean, in double.
MatD brute_box(const MatD& in, int r) {
  MatD out(in.rows(), in.cols());
  for (int y = 0; y < in.rows(); ++y)
    for (int x = 0; x < in.cols(); ++x) {
      double s = 0.0;
      int n = 0;
      for (int v = y - r; v <= y + r; ++v)
        for (int u = x - r; u <= x + r; ++u)
          if (v >= 0 && v < in.rows() && u >= 0 && u < in.cols()) {
            s += in(v, u);
            ++n;
          }
      out(y, x) = s / n;
    }
  return out;
}

MatD brute_guided(const MatD& g, const MatD& p, int r, double eps) {
  const MatD mi = brute_box(g, r);
  const MatD mp = brute_box(p, r);
  const MatD mip = brute_box(g.cwiseProduct(p), r);
  const MatD mii = brute_box(g.cwiseProduct(g), r);
  MatD a = (mip - mi.cwiseProduct(mp)).array() / ((mii - mi.cwiseProduct(mi)).array() + eps);
  MatD b = mp - a.cwiseProduct(mi);
  return brute_box(a, r).cwiseProduct(g) + brute_box(b, r);
}

TEST(BoxFilter, MatchesExplicitWindowSums) {
  const RowMatrixXf img = random_image(23, 31, 1);
  for (int r : {0, 1, 2, 5, 11, 40}) {
    const RowMatrixXf got = box_filter(img, r);
    const MatD want = brute_box(img.cast<double>(), r);
    EXPECT_LT((got.cast<double>() - want).cwiseAbs().maxCoeff(), 1e-6) << "r = " << r;
  }
  // A window larger than the image averages everything.
  const RowMatrixXf all = box_filter(img, 100);
  EXPECT_NEAR(all(0, 0), img.mean(), 1e-6);
  EXPECT_NEAR(all(22, 30), img.mean(), 1e-6);
}

TEST(BoxFilter, LargeImageStaysExact) {
  // Sliding double sums do not drift over a long image.
  const RowMatrixXf img = random_image(700, 40, 2);
  const RowMatrixXf got = box_filter(img, 3);
  const MatD want = brute_box(img.cast<double>(), 3);
  EXPECT_LT((got.cast<double>() - want).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(GuidedFilter, MatchesBruteForce) {
  const RowMatrixXf guide = random_image(29, 37, 3);
  // A smooth-plus-noise input correlated with the guide, so a is far from 0.
  RowMatrixXf input = 0.6f * guide + 0.4f * random_image(29, 37, 4);
  for (int r : {1, 2, 4, 8}) {
    for (float eps : {1e-1f, 1e-2f, 1e-3f}) {
      const RowMatrixXf got = guided_filter(guide, input, r, eps);
      const MatD want = brute_guided(guide.cast<double>(), input.cast<double>(), r, eps);
      EXPECT_LT((got.cast<double>() - want).cwiseAbs().maxCoeff(), 1e-5) << "r = " << r << " eps = " << eps;
    }
  }
}

TEST(GuidedFilter, ReusedGuideEqualsOneShot) {
  const RowMatrixXf guide = random_image(20, 24, 5);
  const GuidedFilter gf(guide, 3, 1e-2f);
  for (std::uint64_t s = 10; s < 13; ++s) {
    const RowMatrixXf p = random_image(20, 24, s);
    const RowMatrixXf q = gf.filter(p);
    EXPECT_EQ(q, guided_filter(guide, p, 3, 1e-2f));
  }
}

TEST(GuidedFilter, KeepsGuideEdgesThatABoxFilterBlurs) {
  // Guide: a vertical step. Input: the same step plus noise.
  const int h = 40, w = 40;
  RowMatrixXf guide(h, w), input(h, w);
  Rng rng(6);
  std::normal_distribution<float> noise(0.0f, 0.05f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      guide(y, x) = x < w / 2 ? 0.2f : 0.8f;
      input(y, x) = guide(y, x) + noise(rng);
    }
  const RowMatrixXf q = guided_filter(guide, input, 4, 1e-3f);
  const RowMatrixXf b = box_filter(input, 4);
  const int y = h / 2;
  // Next to the step the guided output keeps both levels; the box filter mixes them.
  EXPECT_NEAR(q(y, w / 2 - 1), 0.2f, 0.05f);
  EXPECT_NEAR(q(y, w / 2), 0.8f, 0.05f);
  EXPECT_GT(std::abs(b(y, w / 2 - 1) - 0.2f), 0.2f);
  // Flat regions are denoised: residual noise well below the input's 0.05.
  EXPECT_LT((q.block(0, 0, h, w / 2 - 5).array() - 0.2f).matrix().norm() / std::sqrt(h * (w / 2 - 5.0)), 0.02);
}

TEST(GuidedFilter, RejectsBadInput) {
  const RowMatrixXf guide = random_image(8, 9, 7);
  EXPECT_THROW(GuidedFilter(guide, -1, 1e-2f), Error);
  EXPECT_THROW(GuidedFilter(guide, 2, 0.0f), Error);
  EXPECT_THROW(GuidedFilter(RowMatrixXf(), 2, 1e-2f), Error);
  const GuidedFilter gf(guide, 2, 1e-2f);
  EXPECT_THROW(gf.filter(random_image(9, 8, 8)), Error);
  RowMatrixXf nan_input = random_image(8, 9, 9);
  nan_input(3, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(gf.filter(nan_input), Error);
  EXPECT_THROW(box_filter(guide, -2), Error);
  try {
    gf.filter(random_image(9, 8, 8));
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("8x9"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mrf3d

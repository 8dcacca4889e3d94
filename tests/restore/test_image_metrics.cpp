// PSNR, SSIM and the grey conversions against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;

TEST(ImageMetrics, PsnrByHand) {
  Eigen::MatrixXf a = Eigen::MatrixXf::Zero(2, 2), b = a;
  b(0, 1) = 0.1f;  // MSE = 0.01 / 4
  EXPECT_NEAR(compute_psnr(a, b), 10 * std::log10(1 / 0.0025), 1e-5);
  EXPECT_NEAR(compute_psnr(a * 255, b * 255, 255.0), 10 * std::log10(1 / 0.0025), 1e-4);
  EXPECT_TRUE(std::isinf(compute_psnr(a, a)));
  EXPECT_THROW(compute_psnr(a, Eigen::MatrixXf::Zero(3, 2)), Error);
  EXPECT_THROW(compute_psnr(Eigen::MatrixXf(), Eigen::MatrixXf()), Error);
}

TEST(ImageMetrics, SsimOfConstantImagesByHand) {
  // Constant images: σ = 0, so SSIM = (2 μa μb + C1) / (μa² + μb² + C1) with C1 = 0.01².
  const Eigen::MatrixXf a = Eigen::MatrixXf::Constant(11, 11, 0.5f), b = Eigen::MatrixXf::Constant(11, 11, 0.6f);
  const double c1 = 1e-4;
  EXPECT_NEAR(compute_ssim(a, b), (2 * 0.5 * 0.6 + c1) / (0.25 + 0.36 + c1), 1e-6);
  EXPECT_NEAR(compute_ssim(a, a), 1.0, 1e-12);
  EXPECT_THROW(compute_ssim(Eigen::MatrixXf::Zero(10, 20), Eigen::MatrixXf::Zero(10, 20)), Error);
}

TEST(ImageMetrics, SsimMatchesTheDefinitionPerWindow) {
  Rng rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf a(13, 12), b(13, 12);
  for (int i = 0; i < a.size(); ++i) a(i) = u(rng), b(i) = 0.7f * a(i) + 0.3f * u(rng);
  // Brute force: for each of the 3×2 window positions, Gaussian-weighted statistics, SSIM, then the mean.
  double w[11][11], total = 0;
  for (int i = 0; i < 11; ++i)
    for (int j = 0; j < 11; ++j) total += w[i][j] = std::exp(-((i - 5) * (i - 5) + (j - 5) * (j - 5)) / (2 * 2.25));
  double mean_ssim = 0;
  for (int y0 = 0; y0 < 3; ++y0)
    for (int x0 = 0; x0 < 2; ++x0) {
      double ma = 0, mb = 0, saa = 0, sbb = 0, sab = 0;
      for (int i = 0; i < 11; ++i)
        for (int j = 0; j < 11; ++j) {
          const double g = w[i][j] / total, va = a(y0 + i, x0 + j), vb = b(y0 + i, x0 + j);
          ma += g * va, mb += g * vb, saa += g * va * va, sbb += g * vb * vb, sab += g * va * vb;
        }
      saa -= ma * ma, sbb -= mb * mb, sab -= ma * mb;
      const double c1 = 1e-4, c2 = 9e-4;
      mean_ssim += (2 * ma * mb + c1) * (2 * sab + c2) / ((ma * ma + mb * mb + c1) * (saa + sbb + c2)) / 6;
    }
  EXPECT_NEAR(compute_ssim(a, b), mean_ssim, 1e-9);
  EXPECT_LT(compute_ssim(a, b), 0.99);
}

TEST(GreyImage, ConversionsRoundTrip) {
  ColorImage im(256, 2, 3);
  for (int x = 0; x < 256; ++x) {
    for (int c = 0; c < 3; ++c) im.at(x, 0, c) = static_cast<std::uint8_t>(x);
    im.at(x, 1, 0) = 255, im.at(x, 1, 1) = 0, im.at(x, 1, 2) = 0;
  }
  const Eigen::MatrixXf g = to_grey_image(im);
  ASSERT_EQ(g.rows(), 2);
  ASSERT_EQ(g.cols(), 256);
  EXPECT_NEAR(g(1, 7), 0.299f, 1e-6f);
  const ColorImage back = from_grey_image(g);
  for (int x = 0; x < 256; ++x) EXPECT_EQ(back.at(x, 0, 2), x);
  EXPECT_NEAR(to_grey_image(im, 0)(1, 0), 1.0f, 1e-7f);
  EXPECT_THROW(to_grey_image(im, 3), Error);
  Eigen::MatrixXf wild(1, 3);
  wild << -0.2f, 1.7f, std::nanf("");
  const ColorImage clamped = from_grey_image(wild, 1);
  EXPECT_EQ(clamped.at(0, 0), 0);
  EXPECT_EQ(clamped.at(1, 0), 255);
  EXPECT_EQ(clamped.at(2, 0), 0);
}

// The FFT x-step: exact against conjugate gradients in the circular model, close in the interior with padding
// (and closer than an unpadded solve), better than the blurred input as a deconvolution; errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/fft_deconvolution.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "test_data.h"

namespace mrf3d {
namespace {

BlurKernel levin(int i) {
  return read_blur_kernel(test::shared_data() / "images" / "kernels_levin09" /
                          ("levin09_k" + std::to_string(i) + ".txt"));
}

// A crop of Set12 image 01 (cameraman-like, 256×256 grey), in [0, 1].
Eigen::MatrixXf natural_crop(int y0, int x0, int h, int w) {
  const ColorImage img = read_color_image(test::shared_data() / "images" / "set12" / "01.png");
  Eigen::MatrixXf out(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) out(y, x) = img.at(x0 + x, y0 + y, 0) / 255.0f;
  return out;
}

Eigen::MatrixXf add_noise(const Eigen::MatrixXf& m, float sigma, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<float> n(0.0f, sigma);
  Eigen::MatrixXf out = m;
  for (Eigen::Index i = 0; i < out.size(); ++i) out.data()[i] += n(rng);
  return out;
}

double psnr(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  const double mse = (a - b).cast<double>().squaredNorm() / a.size();
  return 10.0 * std::log10(1.0 / mse);
}

TEST(FftDeconvolution, EqualsConjugateGradientsInTheCircularModel) {
  const BlurKernel k = levin(5);  // 13×13
  const Eigen::MatrixXf x = natural_crop(60, 80, 32, 32);
  const Eigen::MatrixXf y = add_noise(blur_image(x, k, ImageBoundary::kCircular), 0.01f, 1);
  const Eigen::MatrixXf zbar = add_noise(x, 0.05f, 2);
  const Eigen::MatrixXf weight = Eigen::MatrixXf::Constant(32, 32, 64.0f);
  const float lambda = 1.0f, beta = 0.002f;
  const Eigen::MatrixXf fft =
      fft_deconvolve_step(y, k, zbar, weight, lambda, beta, {.boundary = ImageBoundary::kCircular});
  int iterations = 0;
  const Eigen::MatrixXf cg =
      solve_deconvolution_step_cg(y, k, zbar, weight, lambda, beta, Eigen::MatrixXf(),
                                  {.boundary = ImageBoundary::kCircular, .tolerance = 1e-9}, &iterations);
  EXPECT_LT((fft - cg).cwiseAbs().maxCoeff(), 1e-4f) << "CG iterations " << iterations;
  // Not the trivial answer: the solution differs from both inputs.
  EXPECT_GT((fft - zbar).cwiseAbs().maxCoeff(), 1e-2f);
  EXPECT_GT((fft - y).cwiseAbs().maxCoeff(), 1e-2f);
}

TEST(FftDeconvolution, PaddingAgreesWithTheExactSolutionInTheInterior) {
  const BlurKernel k = levin(5);  // 13×13
  const int n = 48;
  const Eigen::MatrixXf x = natural_crop(40, 60, n, n);
  const Eigen::MatrixXf y = add_noise(blur_image(x, k, ImageBoundary::kSymmetric), 0.005f, 3);
  const Eigen::MatrixXf zbar = add_noise(x, 0.05f, 4);
  const Eigen::MatrixXf weight = Eigen::MatrixXf::Constant(n, n, 64.0f);
  const float lambda = 1.0f, beta = 0.002f;
  const Eigen::MatrixXf exact = solve_deconvolution_step_cg(y, k, zbar, weight, lambda, beta, Eigen::MatrixXf(),
                                                            {.boundary = ImageBoundary::kSymmetric});
  const Eigen::MatrixXf padded = fft_deconvolve_step(y, k, zbar, weight, lambda, beta);
  const Eigen::MatrixXf unpadded =
      fft_deconvolve_step(y, k, zbar, weight, lambda, beta, {.boundary = ImageBoundary::kCircular});
  const int m = 13;  // interior: one kernel size from the border
  const auto interior_rms = [&](const Eigen::MatrixXf& a) {
    return std::sqrt((a - exact).block(m, m, n - 2 * m, n - 2 * m).squaredNorm() / ((n - 2 * m) * (n - 2.0 * m)));
  };
  const double rms_padded = interior_rms(padded);
  const double rms_unpadded = interior_rms(unpadded);
  // Measured: interior RMS 1.7e-4 padded, 1.2e-3 circular; whole image 0.009 padded, 0.095 circular.
  EXPECT_LT(rms_padded, 2e-3) << "unpadded " << rms_unpadded;
  EXPECT_LT(rms_padded, 0.3 * rms_unpadded);
  const auto whole_rms = [&](const Eigen::MatrixXf& a) { return std::sqrt((a - exact).squaredNorm() / (n * n)); };
  EXPECT_LT(whole_rms(padded), 0.2 * whole_rms(unpadded));
}

TEST(FftDeconvolution, DeblursBetterThanTheBlurredInput) {
  const BlurKernel k = levin(5);  // 13×13
  const int n = std::getenv("MRF3D_SANITIZED") ? 64 : 128;
  const Eigen::MatrixXf x = natural_crop(40, 40, n, n);
  const Eigen::MatrixXf y = add_noise(blur_image(x, k, ImageBoundary::kSymmetric), 0.005f, 5);
  const Eigen::MatrixXf weight = Eigen::MatrixXf::Constant(n, n, 64.0f);
  // β → 0 (β w / λ ≈ 0.013): nearly pure deconvolution, regularised only weakly towards y itself.
  const Eigen::MatrixXf deblurred = fft_deconvolve_step(y, k, y, weight, 1.0f, 2e-4f);
  const double before = psnr(y, x);
  const double after = psnr(deblurred, x);
  // Measured: 23.2 → 30.7 dB at 64×64, 18.8 → 26.8 dB at 128×128.
  EXPECT_GT(after, before + 4.0) << "blurred " << before << " dB, deblurred " << after << " dB";
}

TEST(FftDeconvolution, NonUniformWeightIsApproximateAndCgRefinesIt) {
  const BlurKernel k = levin(5);
  const int n = 40;
  const Eigen::MatrixXf x = natural_crop(100, 100, n, n);
  const Eigen::MatrixXf y = add_noise(blur_image(x, k, ImageBoundary::kSymmetric), 0.005f, 6);
  const Eigen::MatrixXf zbar = add_noise(x, 0.03f, 7);
  Eigen::MatrixXf weight(n, n);  // 8×8 patches at every offset: fewer cover the border pixels
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      weight(i, j) = static_cast<float>(std::min({i + 1, n - i, 8}) * std::min({j + 1, n - j, 8}));
  const float lambda = 1.0f, beta = 0.003f;
  const Eigen::MatrixXf fft = fft_deconvolve_step(y, k, zbar, weight, lambda, beta);
  int iters_cold = 0, iters_warm = 0;
  const DeconvolutionCgOptions cg_options{.boundary = ImageBoundary::kSymmetric, .tolerance = 1e-6};
  const Eigen::MatrixXf exact =
      solve_deconvolution_step_cg(y, k, zbar, weight, lambda, beta, Eigen::MatrixXf(), cg_options, &iters_cold);
  const Eigen::MatrixXf warm =
      solve_deconvolution_step_cg(y, k, zbar, weight, lambda, beta, fft, cg_options, &iters_warm);
  EXPECT_LT((warm - exact).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_LT(iters_warm, iters_cold);
  // The interior (full patch overlap, beyond the padding's reach) already agrees.
  const int m = 16;
  EXPECT_LT((fft - exact).block(m, m, n - 2 * m, n - 2 * m).cwiseAbs().maxCoeff(), 0.02f);
}

TEST(FftDeconvolution, RejectsBadInput) {
  const BlurKernel k = levin(5);
  const Eigen::MatrixXf a = Eigen::MatrixXf::Zero(20, 20);
  const Eigen::MatrixXf w = Eigen::MatrixXf::Constant(20, 20, 64.0f);
  EXPECT_THROW(fft_deconvolve_step(a, k, Eigen::MatrixXf::Zero(20, 21), w, 1.0f, 0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(a, k, a, Eigen::MatrixXf::Zero(19, 20), 1.0f, 0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(a, k, a, w, 0.0f, 0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(a, k, a, w, 1.0f, -0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(a, k, a, -w, 1.0f, 0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(a, k, a, w, 1.0f, 0.1f, {.pad = -2}), Error);
  Eigen::MatrixXf nan = a;
  nan(2, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(fft_deconvolve_step(nan, k, a, w, 1.0f, 0.1f), Error);
  EXPECT_THROW(fft_deconvolve_step(Eigen::MatrixXf::Zero(10, 10), k, Eigen::MatrixXf::Zero(10, 10),
                                   Eigen::MatrixXf::Zero(10, 10), 1.0f, 0.1f),
               InputError);
  EXPECT_THROW(solve_deconvolution_step_cg(a, k, a, w, 1.0f, 0.1f, Eigen::MatrixXf::Zero(3, 3)), Error);
}

}  // namespace
}  // namespace mrf3d

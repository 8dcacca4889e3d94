// Exact EPLL: each half-quadratic step against a direct solution, and denoising a real image.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/QR>
#include <cmath>
#include <cstdlib>
#include <random>

#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/extract_patches.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/restore/simd_kernel.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace fs = std::filesystem;
using namespace mrf3d;

namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// Three random 64-D covariances of different scales and shapes.
GaussianMixture random_prior(int d = 64) {
  Rng rng(21);
  std::normal_distribution<double> n01;
  std::vector<Eigen::MatrixXd> covs;
  for (int k = 0; k < 3; ++k) {
    Eigen::MatrixXd a(d, d);
    for (int i = 0; i < d * d; ++i) a(i) = n01(rng);
    covs.push_back(a * a.transpose() * (0.001 * (k + 1) / d) + 1e-4 * Eigen::MatrixXd::Identity(d, d));
  }
  return make_gaussian_mixture(Eigen::Vector3d(0.2, 0.5, 0.3), covs, "test");
}

Eigen::MatrixXf random_image(int h, int w, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf im(h, w);
  for (int i = 0; i < im.size(); ++i) im(i) = u(rng);
  return im;
}

// log π_k N(c; 0, Σ_k + sI) in double, straight from the definition.
double log_density(const GaussianMixture& g, int k, const Eigen::VectorXd& c, double s) {
  const Eigen::MatrixXd m = g.covariances[k] + s * Eigen::MatrixXd::Identity(c.size(), c.size());
  const Eigen::LLT<Eigen::MatrixXd> llt(m);
  const Eigen::MatrixXd l = llt.matrixL();
  return std::log(g.weights(k)) - l.diagonal().array().log().sum() - 0.5 * c.dot(llt.solve(c));
}

Eigen::MatrixXf add_noise(const Eigen::MatrixXf& clean, float sigma, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<float> n(0, sigma);
  Eigen::MatrixXf out = clean;
  for (int i = 0; i < out.size(); ++i) out(i) += n(rng);
  return out;
}

}  // namespace

TEST(Epll, ZStepEqualsTheDirectMinimiserOfItsEnergy) {
  const GaussianMixture g = random_prior();
  const double beta = 900.0, s = 1.0 / beta;
  const Eigen::MatrixXf x = random_image(11, 10, 3);
  const EpllStage stage = prepare_epll_stage(g, beta);
  Eigen::MatrixXf sum;
  std::vector<std::int32_t> chosen;
  epll_z_step(x, stage, sum, nullptr, &chosen);
  ASSERT_EQ(chosen.size(), 4u * 3u);
  // Reference: per patch, argmax of eq. 5.9 and the minimiser of β/2‖z − c‖² + ½ zᵀΣ⁻¹z from its normal equations.
  Eigen::MatrixXd ref = Eigen::MatrixXd::Zero(11, 10);
  int distinct = 0;
  for (int x0 = 0; x0 < 3; ++x0)
    for (int y0 = 0; y0 < 4; ++y0) {
      Eigen::VectorXd c(64);
      for (int dx = 0; dx < 8; ++dx)
        for (int dy = 0; dy < 8; ++dy) c(dx * 8 + dy) = x(y0 + dy, x0 + dx);
      const double mean = c.mean();
      c.array() -= mean;
      int best = 0;
      for (int k = 1; k < 3; ++k)
        if (log_density(g, k, c, s) > log_density(g, best, c, s)) best = k;
      EXPECT_EQ(chosen[x0 * 4 + y0], best) << "patch " << x0 << "," << y0;
      distinct |= 1 << best;
      const Eigen::MatrixXd normal = beta * Eigen::MatrixXd::Identity(64, 64) + g.covariances[best].inverse();
      const Eigen::VectorXd z = normal.ldlt().solve(beta * c).array() + mean;
      for (int dx = 0; dx < 8; ++dx)
        for (int dy = 0; dy < 8; ++dy) ref(y0 + dy, x0 + dx) += z(dx * 8 + dy);
    }
  EXPECT_LT((sum.cast<double>() - ref).cwiseAbs().maxCoeff(), 1e-4);
  // Given components reproduce the exact result; out-of-range ones are refused.
  Eigen::MatrixXf again;
  epll_z_step(x, stage, again, &chosen);
  EXPECT_EQ(again, sum);
  std::vector<std::int32_t> bad(chosen.size(), 3);
  EXPECT_THROW(epll_z_step(x, stage, again, &bad), Error);
  EXPECT_THROW(epll_z_step(Eigen::MatrixXf::Zero(7, 20), stage, again), Error);
  (void)distinct;
}

// On an AVX2 + FMA CPU the exact selection scores with the indexed rescoring's kernel at rank d (stage.scan); it
// must choose what Eigen's per-component GEMMs choose, and give the same patch sums.
TEST(Epll, ExactScanKernelChoosesAsTheGemmScores) {
  const GaussianMixture g = random_prior();
  const EpllStage stage = prepare_epll_stage(g, 400.0);
  EXPECT_EQ(stage.scan.heads_by_dim.empty(), !avx2_fma_supported());
  if (stage.scan.heads_by_dim.empty()) GTEST_SKIP() << "no AVX2 + FMA on this CPU";
  EpllStage gemm = stage;
  gemm.scan = {};
  const Eigen::MatrixXf x = random_image(45, 38, 9);
  Eigen::MatrixXf fast, ref;
  std::vector<std::int32_t> chosen_fast, chosen_ref;
  epll_z_step(x, stage, fast, nullptr, &chosen_fast);
  epll_z_step(x, gemm, ref, nullptr, &chosen_ref);
  EXPECT_EQ(chosen_fast, chosen_ref);
  EXPECT_LT((fast - ref).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_EQ(prepare_epll_stage(g, 400.0, /*with_wiener=*/false).scan.heads_by_dim.size(), 0u);
}

TEST(Epll, XStepEqualsDirectMinimisation) {
  const int h = 10, w = 9, p = 8;
  const Eigen::MatrixXf y = random_image(h, w, 4);
  const double lambda = 3.0, beta = 7.0;
  // Arbitrary patch estimates z_i and the dense normal equations of λ/2‖y − x‖² + β/2 Σ‖P_i x − z_i‖².
  Eigen::MatrixXd normal = lambda * Eigen::MatrixXd::Identity(h * w, h * w);
  Eigen::VectorXd rhs = lambda * y.cast<double>().reshaped();
  Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(h, w);
  Rng rng(8);
  std::normal_distribution<float> n01;
  for (int x0 = 0; x0 + p <= w; ++x0)
    for (int y0 = 0; y0 + p <= h; ++y0)
      for (int dx = 0; dx < p; ++dx)
        for (int dy = 0; dy < p; ++dy) {
          const float z = n01(rng);
          const int j = (x0 + dx) * h + (y0 + dy);  // column-major pixel index
          normal(j, j) += beta;
          rhs(j) += beta * z;
          sum(y0 + dy, x0 + dx) += z;
        }
  const Eigen::VectorXd direct = normal.ldlt().solve(rhs);
  const Eigen::MatrixXf x = epll_x_step(y, sum, lambda, beta, p);
  EXPECT_LT((x.cast<double>().reshaped() - direct).cwiseAbs().maxCoeff(), 1e-5);
}

// Zoran & Weiss's step: the per-pixel patch average weighed as if p² patches covered the pixel. Where p² patches do
// cover it, that is the exact minimiser; elsewhere the formula, computed here by counting the covering patches.
TEST(Epll, ZoranWeissXStepWeighsEveryPixelLikeAnInteriorOne) {
  const int h = 20, w = 18, p = 8;
  const Eigen::MatrixXf y = random_image(h, w, 5);
  const Eigen::MatrixXf sum = 10.0f * random_image(h, w, 6);
  const double lambda = 3.0, beta = 7.0;
  const Eigen::MatrixXf exact = epll_x_step(y, sum, lambda, beta, p, true);
  const Eigen::MatrixXf zw = epll_x_step(y, sum, lambda, beta, p, false);
  int interior = 0;
  for (int xx = 0; xx < w; ++xx)
    for (int yy = 0; yy < h; ++yy) {
      int c = 0;
      for (int x0 = 0; x0 + p <= w; ++x0)
        for (int y0 = 0; y0 + p <= h; ++y0) c += xx >= x0 && xx < x0 + p && yy >= y0 && yy < y0 + p;
      const double want = (lambda * y(yy, xx) + beta * p * p * (sum(yy, xx) / c)) / (lambda + beta * p * p);
      EXPECT_NEAR(zw(yy, xx), want, 1e-5 * std::max(1.0, std::abs(want))) << yy << "," << xx;
      if (c == p * p) {
        EXPECT_NEAR(zw(yy, xx), exact(yy, xx), 1e-5) << yy << "," << xx;
        ++interior;
      } else {
        // Fewer covering patches: the exact minimiser leans further towards the noisy pixel.
        const double to_noisy_exact = std::abs(exact(yy, xx) - y(yy, xx)),
                     to_noisy_zw = std::abs(zw(yy, xx) - y(yy, xx));
        const double avg = sum(yy, xx) / c;
        if (std::abs(avg - y(yy, xx)) > 1e-3) {
          EXPECT_LT(to_noisy_exact, to_noisy_zw) << yy << "," << xx;
        }
      }
    }
  EXPECT_GT(interior, 0);
}

TEST(Epll, RejectsBadArguments) {
  const GaussianMixture g = random_prior();
  const Eigen::MatrixXf im = random_image(16, 16, 1);
  EXPECT_THROW(epll_denoise(im, 0.0f, g), Error);
  EXPECT_THROW(epll_denoise(im, -0.1f, g), Error);
  EXPECT_THROW(epll_denoise(random_image(7, 16, 1), 0.1f, g), Error);
  Eigen::MatrixXf nan = im;
  nan(3, 3) = std::nanf("");
  EXPECT_THROW(epll_denoise(nan, 0.1f, g), Error);
  EXPECT_THROW(epll_denoise(Eigen::MatrixXf(), 0.1f, g), Error);
  const GaussianMixture odd = random_prior(5);
  EXPECT_THROW(epll_denoise(im, 0.1f, odd), Error);
}

TEST(Epll, DenoisesARealImageByMoreThan8dB) {
  // Prior: K components trained here on DC-removed 8×8 patches of Train400 images.
  const fs::path train = test::shared_data() / "images/train400";
  const fs::path clean_path = test::shared_data() / "images/set12/02.png";
  if (!fs::exists(train) || !fs::exists(clean_path)) GTEST_SKIP() << "shared images not found";
  const bool small = sanitized();
  std::vector<Eigen::MatrixXf> images;
  for (int i = 1; i <= (small ? 4 : 20); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "test_%03d.png", i);
    images.push_back(to_grey_image(read_color_image(train / name)));
  }
  PatchExtraction pe;
  pe.count = small ? 3000 : 20000;
  Rng rng(1);
  const Eigen::MatrixXf patches = extract_patches(images, pe, rng);
  GaussianMixtureTraining opt;
  opt.components = small ? 5 : 10;
  opt.iterations = small ? 4 : 15;
  opt.seed = 2;
  const GaussianMixture prior = train_gaussian_mixture(patches, opt);

  const int n = small ? 48 : 128;
  const Eigen::MatrixXf clean = to_grey_image(read_color_image(clean_path)).block(64, 64, n, n);
  const float sigma = 25.0f / 255.0f;
  const Eigen::MatrixXf noisy = add_noise(clean, sigma, 5);
  EpllDiagnostics diag;
  EpllOptions eo;
  eo.keep_components = true;
  const Eigen::MatrixXf out = epll_denoise(noisy, sigma, prior, eo, &diag);
  const double before = compute_psnr(clean, noisy), after = compute_psnr(clean, out);
  EXPECT_GT(after - before, 8.0) << "PSNR " << before << " -> " << after;
  EXPECT_GT(compute_ssim(clean, out), compute_ssim(clean, noisy) + 0.2);
  ASSERT_EQ(diag.betas.size(), 5u);
  EXPECT_NEAR(diag.betas[4], 32.0 / (sigma * sigma), 1e-3);
  ASSERT_EQ(diag.components.size(), 5u);
  EXPECT_EQ(diag.patches, std::int64_t(n - 7) * (n - 7));
  RecordProperty("psnr_gain_db", std::to_string(after - before));
  std::printf("EPLL %dx%d K=%d: PSNR %.2f -> %.2f dB, %.3f s\n", n, n, prior.size(), before, after, diag.seconds);
  // The result does not depend on the thread count.
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  EXPECT_EQ(epll_denoise(noisy, sigma, prior), out);
}

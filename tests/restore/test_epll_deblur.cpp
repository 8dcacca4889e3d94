// EPLL non-blind deconvolution: on a real crop blurred with a Levin kernel plus 1 % noise it beats the blurred input
// and the best Wiener (Tikhonov) deconvolution; the selector hook; bad arguments.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/epll_deblur.h"
#include "mrf3d/restore/extract_patches.h"
#include "mrf3d/restore/fft_deconvolution.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "test_data.h"

namespace fs = std::filesystem;
using namespace mrf3d;

namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

fs::path images() { return test::shared_data() / "images"; }

BlurKernel levin(int i) {
  return read_blur_kernel(images() / "kernels_levin09" / ("levin09_k" + std::to_string(i) + ".txt"));
}

Eigen::MatrixXf add_noise(const Eigen::MatrixXf& clean, float sigma, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<float> n(0, sigma);
  Eigen::MatrixXf out = clean;
  for (int i = 0; i < out.size(); ++i) out(i) += n(rng);
  return out;
}

// A small prior trained here on DC-removed 8×8 patches of a few Train400 images.
const GaussianMixture& small_prior() {
  static const GaussianMixture prior = [] {
    const bool small = sanitized();
    std::vector<Eigen::MatrixXf> ims;
    for (int i = 1; i <= (small ? 4 : 12); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "test_%03d.png", i);
      ims.push_back(to_grey_image(read_color_image(images() / "train400" / name)));
    }
    PatchExtraction pe;
    pe.count = small ? 3000 : 12000;
    Rng rng(1);
    GaussianMixtureTraining opt;
    opt.components = small ? 5 : 10;
    opt.iterations = small ? 4 : 12;
    opt.seed = 2;
    return train_gaussian_mixture(extract_patches(ims, pe, rng), opt);
  }();
  return prior;
}

bool have_data() {
  return fs::exists(images() / "train400/test_001.png") && fs::exists(images() / "set12/02.png") &&
         fs::exists(images() / "kernels_levin09/levin09_k1.txt");
}

// Wiener deconvolution with a constant noise-to-signal ratio: argmin ‖k ∗ x − y‖² + nsr ‖x − ȳ‖² (ȳ = mean of y,
// so the brightness is kept) by the same padded FFT solve; the best nsr of a wide grid against the truth (an
// oracle-tuned baseline).
double best_wiener_psnr(const Eigen::MatrixXf& clean, const Eigen::MatrixXf& y, const BlurKernel& k) {
  const Eigen::MatrixXf mean = Eigen::MatrixXf::Constant(y.rows(), y.cols(), y.mean());
  const Eigen::MatrixXf ones = Eigen::MatrixXf::Ones(y.rows(), y.cols());
  double best = -1e9;
  for (double nsr = 1e-4; nsr < 1.0; nsr *= 2)
    best = std::max(best, compute_psnr(clean, fft_deconvolve_step(y, k, mean, ones, 1.0f, float(nsr))));
  return best;
}

}  // namespace

TEST(EpllDeblur, PatchCountImage) {
  const Eigen::MatrixXf c = patch_count_image(10, 9, 8);
  EXPECT_EQ(c(0, 0), 1.0f);
  EXPECT_EQ(c(9, 8), 1.0f);
  EXPECT_EQ(c(5, 4), 3.0f * 2.0f);  // rows 5: patches y0 ∈ {0,1,2}; column 4: x0 ∈ {0,1}
  EXPECT_EQ(c.sum(), 3.0f * 2.0f * 64.0f);
  EXPECT_EQ(patch_count_image(40, 40, 8)(20, 20), 64.0f);
}

TEST(EpllDeblur, BeatsTheBlurredInputAndWienerOnARealImage) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const int n = sanitized() ? 64 : 96;
  const Eigen::MatrixXf clean = to_grey_image(read_color_image(images() / "set12/02.png")).block(80, 80, n, n);
  const BlurKernel k = levin(1);  // 19×19
  const float sigma = 0.01f;
  const Eigen::MatrixXf y = add_noise(blur_image(clean, k), sigma, 7);
  EpllDiagnostics diag;
  EpllOptions options = epll_deblur_options();
  int iterations = 0;
  options.on_iteration = [&] { ++iterations; };
  const Eigen::MatrixXf out = epll_deblur(y, k, sigma, small_prior(), options, {}, &diag);
  const double blurred = compute_psnr(clean, y), wiener = best_wiener_psnr(clean, y, k),
               epll = compute_psnr(clean, out);
  std::printf("deblur %dx%d %s K=%d: blurred %.2f, best Wiener %.2f, EPLL %.2f dB (%.2f s)\n", n, n, k.source.c_str(),
              small_prior().size(), blurred, wiener, epll, diag.seconds);
  EXPECT_GT(epll, blurred + 3.0);
  EXPECT_GT(epll, wiener + 1.0);
  EXPECT_GT(compute_ssim(clean, out), compute_ssim(clean, y) + 0.1);
  EXPECT_EQ(iterations, 7);
  ASSERT_EQ(diag.betas.size(), 7u);
  EXPECT_NEAR(diag.betas.front(), 50.0, 1e-3);  // the Zoran–Weiss schedule at 1 % noise
  EXPECT_NEAR(diag.betas.back(), 3200.0, 0.1);

  // The selector hook: handing back the brute-force choice reproduces the exact result exactly.
  EpllOptions hooked = epll_deblur_options();
  int calls = 0;
  hooked.select_components = [&](const Eigen::MatrixXf& x, const EpllStage& stage, std::vector<std::int32_t>& c) {
    ++calls;
    Eigen::MatrixXf unused;
    epll_z_step(x, stage, unused, nullptr, &c);
  };
  // (FFT-only x-steps from here on: the hooks do not depend on the x-step, and it keeps the test short.)
  const EpllDeconvolutionOptions fft_only{.cg_iterations = 0};
  const Eigen::MatrixXf out_fft = epll_deblur(y, k, sigma, small_prior(), epll_deblur_options(), fft_only);
  EXPECT_EQ(epll_deblur(y, k, sigma, small_prior(), hooked, fft_only), out_fft);
  EXPECT_EQ(calls, 7);
  EXPECT_GT(compute_psnr(clean, out), compute_psnr(clean, out_fft));  // the default CG refinement helps
  // A constant selector (component 0 everywhere) is used, and changes the result.
  hooked.select_components = [](const Eigen::MatrixXf& x, const EpllStage&, std::vector<std::int32_t>& c) {
    c.assign(std::size_t(x.rows() - 7) * (x.cols() - 7), 0);
  };
  EXPECT_NE(epll_deblur(y, k, sigma, small_prior(), hooked, fft_only), out_fft);

  // Thread count does not change the result.
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  EXPECT_EQ(epll_deblur(y, k, sigma, small_prior()), out);
}

TEST(EpllDeblur, CgRefinementBeatsTheFftAloneAtTheBorder) {
  // The FFT x-step uses the interior patch count everywhere and a periodic model of the blur; CG iterations on the
  // exact (symmetric-boundary) model repair the border band.
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const int n = sanitized() ? 40 : 64;
  const Eigen::MatrixXf clean = to_grey_image(read_color_image(images() / "set12/05.png")).block(60, 60, n, n);
  const BlurKernel k = levin(sanitized() ? 5 : 1);
  const Eigen::MatrixXf y = add_noise(blur_image(clean, k), 0.01f, 3);
  const EpllOptions options = epll_deblur_options();
  const Eigen::MatrixXf fft = epll_deblur(y, k, 0.01f, small_prior(), options, {.cg_iterations = 0});
  const Eigen::MatrixXf cg = epll_deblur(y, k, 0.01f, small_prior(), options);  // default: 20 CG iterations
  const int b = int(k.weights.rows());
  const auto border_psnr = [&](const Eigen::MatrixXf& x) {
    Eigen::MatrixXf d = x - clean;
    d.block(b, b, n - 2 * b, n - 2 * b).setZero();
    const double count = double(n) * n - double(n - 2 * b) * (n - 2 * b);
    return 10 * std::log10(count / d.cast<double>().squaredNorm());
  };
  std::printf("border band %d px: FFT %.2f dB, FFT + 20 CG %.2f dB; whole %.2f vs %.2f dB\n", b, border_psnr(fft),
              border_psnr(cg), compute_psnr(clean, fft), compute_psnr(clean, cg));
  EXPECT_GT(border_psnr(cg), border_psnr(fft) + (sanitized() ? 0.0 : 1.0));
  EXPECT_GT(compute_psnr(clean, cg), compute_psnr(clean, fft));
}

TEST(EpllDeblur, RejectsBadArguments) {
  if (!have_data()) GTEST_SKIP() << "shared images not found";
  const GaussianMixture& g = small_prior();
  const BlurKernel k = levin(5);  // 13×13
  const Eigen::MatrixXf im = Eigen::MatrixXf::Constant(20, 20, 0.5f);
  EXPECT_THROW(epll_deblur(im, k, 0.0f, g), Error);
  EXPECT_THROW(epll_deblur(im, k, -0.01f, g), Error);
  EXPECT_THROW(epll_deblur(Eigen::MatrixXf::Constant(12, 30, 0.5f), k, 0.01f, g), InputError);  // kernel too tall
  Eigen::MatrixXf nan = im;
  nan(3, 3) = std::nanf("");
  EXPECT_THROW(epll_deblur(nan, k, 0.01f, g), Error);
  EXPECT_THROW(epll_deblur(im, k, 0.01f, g, epll_deblur_options(), {.cg_iterations = -1}), Error);
  try {
    epll_deblur(Eigen::MatrixXf::Constant(10, 10, 0.5f), k, 0.01f, g);
    FAIL() << "a 13x13 kernel on a 10x10 image was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("larger"), std::string::npos) << e.what();
  }
}

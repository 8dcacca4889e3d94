// Blur kernels: the Levin et al. 2009 kernels load and validate; malformed text is rejected with its position;
// blur_image places the kernel as a true convolution and blur_image_adjoint is its transpose for every boundary.
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "test_data.h"

namespace mrf3d {
namespace {

std::filesystem::path levin(int i) {
  return test::shared_data() / "images" / "kernels_levin09" / ("levin09_k" + std::to_string(i) + ".txt");
}

TEST(BlurKernel, ReadsTheLevinKernels) {
  const int sizes[8] = {19, 17, 15, 27, 13, 21, 23, 23};
  for (int i = 1; i <= 8; ++i) {
    const BlurKernel k = read_blur_kernel(levin(i));
    EXPECT_EQ(k.weights.rows(), sizes[i - 1]) << i;
    EXPECT_EQ(k.weights.cols(), sizes[i - 1]) << i;
    EXPECT_NEAR(k.weights.cast<double>().sum(), 1.0, 1e-6) << i;
    EXPECT_GE(k.weights.minCoeff(), 0.0f) << i;
    EXPECT_GT(k.weights.maxCoeff(), 0.01f) << i;  // a motion blur, not a flat box
  }
}

std::string error_of(const std::string& text) {
  try {
    parse_blur_kernel(text, "k.txt");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(BlurKernel, RejectsMalformedKernels) {
  EXPECT_NE(error_of("0.5 0.5\n0 x\n").find("k.txt: line 2"), std::string::npos) << error_of("0.5 0.5\n0 x\n");
  EXPECT_NE(error_of("0.25 0.25\n0.5\n").find("line 2"), std::string::npos);
  EXPECT_NE(error_of("\n  \n").find("no kernel rows"), std::string::npos);
  EXPECT_NE(error_of("1.5 -0.5\n").find("negative"), std::string::npos);
  EXPECT_NE(error_of("0.5 0.6\n").find("sums to"), std::string::npos);
  EXPECT_NE(error_of("0.5 nan\n").find("not"), std::string::npos);
  EXPECT_THROW(read_blur_kernel("/nonexistent/kernel.txt"), InputError);
  // Within 1e-3 of 1 it is accepted and renormalised exactly.
  const BlurKernel k = parse_blur_kernel("0.2 0.2\r\n0.2 0.4004\n", "k.txt");
  EXPECT_NEAR(k.weights.sum(), 1.0f, 1e-6f);
  EXPECT_EQ(k.weights.rows(), 2);
}

TEST(BlurKernel, BlurIsATrueConvolution) {
  const BlurKernel k = read_blur_kernel(levin(5));  // 13×13
  Eigen::MatrixXf delta = Eigen::MatrixXf::Zero(31, 29);
  delta(15, 14) = 1.0f;
  for (ImageBoundary b : {ImageBoundary::kCircular, ImageBoundary::kReplicate, ImageBoundary::kSymmetric}) {
    const Eigen::MatrixXf y = blur_image(delta, k, b);
    // (k ∗ δ)(15 + a − 6, 14 + b − 6) = k(a, b)
    EXPECT_LT((y.block(15 - 6, 14 - 6, 13, 13) - k.weights).cwiseAbs().maxCoeff(), 1e-7f);
    EXPECT_NEAR(y.sum(), 1.0f, 1e-5f);
  }
  // A constant image stays constant under every boundary (the kernel sums to 1).
  const Eigen::MatrixXf c = Eigen::MatrixXf::Constant(20, 17, 0.3f);
  for (ImageBoundary b : {ImageBoundary::kCircular, ImageBoundary::kReplicate, ImageBoundary::kSymmetric})
    EXPECT_LT((blur_image(c, k, b).array() - 0.3f).abs().maxCoeff(), 1e-6f);
  // Circular: a delta at the corner wraps around.
  Eigen::MatrixXf corner = Eigen::MatrixXf::Zero(20, 17);
  corner(0, 0) = 1.0f;
  const Eigen::MatrixXf yc = blur_image(corner, k, ImageBoundary::kCircular);
  EXPECT_FLOAT_EQ(yc(20 - 6, 17 - 6), k.weights(0, 0));
  EXPECT_FLOAT_EQ(yc(6, 6), k.weights(12, 12));
}

TEST(BlurKernel, AdjointIsTheTranspose) {
  const BlurKernel k = read_blur_kernel(levin(3));  // 15×15
  Rng rng(1);
  std::normal_distribution<double> n01;
  Eigen::MatrixXd x(20, 23), y(20, 23);
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    x.data()[i] = n01(rng);
    y.data()[i] = n01(rng);
  }
  for (ImageBoundary b : {ImageBoundary::kCircular, ImageBoundary::kReplicate, ImageBoundary::kSymmetric}) {
    const double lhs = blur_image<double>(x, k, b).cwiseProduct(y).sum();
    const double rhs = x.cwiseProduct(blur_image_adjoint<double>(y, k, b)).sum();
    EXPECT_NEAR(lhs, rhs, 1e-6 * std::abs(lhs) + 1e-9) << static_cast<int>(b);
  }
}

TEST(BlurKernel, RejectsAKernelLargerThanTheImage) {
  const BlurKernel k = read_blur_kernel(levin(4));  // 27×27
  try {
    blur_image(Eigen::MatrixXf::Zero(40, 20).eval(), k);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("larger than the 20x40 image"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("levin09_k4.txt"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace mrf3d

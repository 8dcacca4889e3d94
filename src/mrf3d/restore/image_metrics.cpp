#include "mrf3d/restore/image_metrics.h"

#include <cmath>
#include <limits>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
void check_sizes(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b, const char* what, Eigen::Index min_size) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    throw Error(std::string(what) + ": image sizes differ (" + std::to_string(a.cols()) + "x" +
                std::to_string(a.rows()) + " vs " + std::to_string(b.cols()) + "x" + std::to_string(b.rows()) + ")");
  if (a.rows() < min_size || a.cols() < min_size)
    throw Error(std::string(what) + ": image smaller than " + std::to_string(min_size) + "x" +
                std::to_string(min_size));
}

// Separable "valid" correlation with a symmetric 1-D kernel, in double.
Eigen::MatrixXd filter_valid(const Eigen::MatrixXd& in, const Eigen::VectorXd& k) {
  const Eigen::Index n = k.size(), rows = in.rows() - n + 1, cols = in.cols() - n + 1;
  Eigen::MatrixXd tmp = Eigen::MatrixXd::Zero(rows, in.cols());
  for (Eigen::Index i = 0; i < n; ++i) tmp += k(i) * in.middleRows(i, rows);
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(rows, cols);
  for (Eigen::Index j = 0; j < n; ++j) out += k(j) * tmp.middleCols(j, cols);
  return out;
}
}  // namespace

double compute_psnr(const Eigen::MatrixXf& reference, const Eigen::MatrixXf& test, double peak) {
  check_sizes(reference, test, "PSNR", 1);
  const double mse = (reference.cast<double>() - test.cast<double>()).squaredNorm() / double(reference.size());
  if (mse == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(peak * peak / mse);
}

double compute_ssim(const Eigen::MatrixXf& reference, const Eigen::MatrixXf& test, double peak) {
  constexpr int kWindow = 11;
  constexpr double kSigma = 1.5;
  check_sizes(reference, test, "SSIM", kWindow);
  Eigen::VectorXd k(kWindow);
  for (int i = 0; i < kWindow; ++i) {
    const double d = i - (kWindow - 1) / 2.0;
    k(i) = std::exp(-d * d / (2 * kSigma * kSigma));
  }
  k /= k.sum();  // the 2-D window k kᵀ then sums to 1
  const Eigen::MatrixXd a = reference.cast<double>(), b = test.cast<double>();
  const Eigen::MatrixXd mu_a = filter_valid(a, k), mu_b = filter_valid(b, k);
  const Eigen::MatrixXd aa = filter_valid(a.cwiseProduct(a), k) - mu_a.cwiseProduct(mu_a);
  const Eigen::MatrixXd bb = filter_valid(b.cwiseProduct(b), k) - mu_b.cwiseProduct(mu_b);
  const Eigen::MatrixXd ab = filter_valid(a.cwiseProduct(b), k) - mu_a.cwiseProduct(mu_b);
  const double c1 = (0.01 * peak) * (0.01 * peak), c2 = (0.03 * peak) * (0.03 * peak);
  const Eigen::ArrayXXd num = (2 * mu_a.cwiseProduct(mu_b).array() + c1) * (2 * ab.array() + c2);
  const Eigen::ArrayXXd den = (mu_a.array().square() + mu_b.array().square() + c1) * (aa.array() + bb.array() + c2);
  return (num / den).mean();
}

}  // namespace mrf3d

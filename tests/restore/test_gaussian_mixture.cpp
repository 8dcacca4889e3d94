// EM training of the zero-mean GMM patch prior, its file format, and patch extraction.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <random>

#include "mrf3d/restore/extract_patches.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace fs = std::filesystem;
using namespace mrf3d;

namespace {

struct Truth {
  Eigen::VectorXd weights;
  std::vector<Eigen::MatrixXd> covs;
};

// Three elongated zero-mean Gaussians in 4-D pointing in different directions.
Truth synthetic_truth() {
  Truth t;
  t.weights = Eigen::Vector3d(0.5, 0.3, 0.2);
  Rng rng(7);
  std::normal_distribution<double> n01;
  for (int k = 0; k < 3; ++k) {
    Eigen::MatrixXd a(4, 4);
    for (int i = 0; i < 16; ++i) a(i) = n01(rng);
    Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
    const Eigen::MatrixXd q = qr.householderQ();
    Eigen::Vector4d scale(0.05, 0.1, 0.3, 4.0);
    t.covs.push_back(q * scale.asDiagonal() * q.transpose());
  }
  return t;
}

Eigen::MatrixXf draw(const Truth& t, int n, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<double> n01;
  std::discrete_distribution<int> pick(t.weights.data(), t.weights.data() + t.weights.size());
  std::vector<Eigen::MatrixXd> chol;
  for (const auto& c : t.covs) chol.push_back(Eigen::LLT<Eigen::MatrixXd>(c).matrixL());
  Eigen::MatrixXf x(4, n);
  for (int j = 0; j < n; ++j) {
    Eigen::Vector4d z;
    for (int i = 0; i < 4; ++i) z(i) = n01(rng);
    x.col(j) = (chol[pick(rng)] * z).cast<float>();
  }
  return x;
}

double relative_frobenius(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

GaussianMixture small_mixture() {
  Truth t = synthetic_truth();
  return make_gaussian_mixture(t.weights, t.covs, "test");
}

}  // namespace

TEST(GaussianMixture, EmRecoversAKnownMixture) {
  const Truth truth = synthetic_truth();
  const Eigen::MatrixXf x = draw(truth, 6000, 11);
  GaussianMixtureTraining opt;
  opt.components = 3;
  opt.iterations = 60;
  opt.regularization = 0;
  opt.seed = 3;
  std::vector<double> ll;
  opt.on_iteration = [&](int, double v) { ll.push_back(v); };
  const GaussianMixture gmm = train_gaussian_mixture(x, opt);
  ASSERT_EQ(gmm.size(), 3);
  ASSERT_EQ(ll.size(), 60u);
  for (std::size_t i = 1; i < ll.size(); ++i) EXPECT_GE(ll[i], ll[i - 1] - 1e-6) << "EM never lowers the likelihood";
  // Match each true component to the fitted one with the closest covariance.
  std::vector<int> used;
  for (int k = 0; k < 3; ++k) {
    int best = -1;
    double err = 1e9;
    for (int j = 0; j < 3; ++j) {
      const double e = relative_frobenius(gmm.covariances[j], truth.covs[k]);
      if (e < err && std::find(used.begin(), used.end(), j) == used.end()) err = e, best = j;
    }
    used.push_back(best);
    EXPECT_NEAR(gmm.weights(best), truth.weights(k), 0.03) << "component " << k;
    EXPECT_LT(err, 0.1) << "component " << k << ": relative Frobenius error of the covariance";
  }
  // The fit is at least as likely as the truth on its own training data.
  EXPECT_GE(mean_log_likelihood(gmm, x), mean_log_likelihood(small_mixture(), x) - 1e-3);
}

TEST(GaussianMixture, EmIsDeterministicAndThreadIndependent) {
  const Eigen::MatrixXf x = draw(synthetic_truth(), 3000, 5);
  GaussianMixtureTraining opt;
  opt.components = 4;
  opt.iterations = 5;
  opt.seed = 9;
  const GaussianMixture a = train_gaussian_mixture(x, opt);
  GaussianMixture b;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    b = train_gaussian_mixture(x, opt);
  }
  EXPECT_EQ(a.weights, b.weights);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(a.covariances[k], b.covariances[k]);
  opt.seed = 10;
  const GaussianMixture c = train_gaussian_mixture(x, opt);
  EXPECT_NE(a.weights, c.weights) << "another seed, another initialisation";
}

TEST(GaussianMixture, RejectsBadInput) {
  GaussianMixtureTraining opt;
  opt.components = 10;
  EXPECT_THROW(train_gaussian_mixture(Eigen::MatrixXf::Random(4, 5), opt), Error);
  Eigen::MatrixXf nan = Eigen::MatrixXf::Random(4, 50);
  nan(2, 3) = std::nanf("");
  EXPECT_THROW(train_gaussian_mixture(nan, opt), Error);
  Eigen::Matrix2d not_pd;
  not_pd << 1, 2, 2, 1;
  EXPECT_THROW(make_gaussian_mixture(Eigen::Vector2d(1, 1), {Eigen::Matrix2d::Identity(), not_pd}, "x"), InputError);
  Eigen::Matrix2d asym;
  asym << 1, 0.5, 0, 1;
  EXPECT_THROW(make_gaussian_mixture(Eigen::VectorXd::Ones(1), {asym}, "x"), InputError);
  EXPECT_THROW(
      make_gaussian_mixture(Eigen::Vector2d(1, -1), {Eigen::Matrix2d::Identity(), Eigen::Matrix2d::Identity()}, "x"),
      InputError);
  const GaussianMixture g =
      make_gaussian_mixture(Eigen::Vector2d(1, 3), {Eigen::Matrix2d::Identity(), 2 * Eigen::Matrix2d::Identity()}, "x");
  EXPECT_DOUBLE_EQ(g.weights(1), 0.75);
  EXPECT_NEAR(g.eigenvalues[1](0), 2.0, 1e-12);
}

TEST(GaussianMixture, FileRoundTripAndDamagedFiles) {
  const fs::path dir = test::fresh_temp_dir("gmm_file");
  const GaussianMixture g = small_mixture();
  const fs::path path = dir / "prior.gmm";
  write_gaussian_mixture(path, g);
  const GaussianMixture r = read_gaussian_mixture(path);
  ASSERT_EQ(r.size(), 3);
  EXPECT_EQ(r.weights, g.weights);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(r.covariances[k], g.covariances[k]);
  EXPECT_NEAR(
      (r.eigenvectors[2] * r.eigenvalues[2].asDiagonal() * r.eigenvectors[2].transpose() - g.covariances[2]).norm(),
      0.0, 1e-12);

  std::ifstream in(path, std::ios::binary);
  const std::string bytes{std::istreambuf_iterator<char>(in), {}};
  const fs::path cut = dir / "cut.gmm";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() - 20);
  EXPECT_THROW(read_gaussian_mixture(cut), InputError);
  std::string flipped = bytes;
  flipped[flipped.size() - 5] ^= 0x10;
  std::ofstream(dir / "flip.gmm", std::ios::binary) << flipped;
  EXPECT_THROW(read_gaussian_mixture(dir / "flip.gmm"), InputError);
  BinaryWriter w;
  w.write_pod<std::uint32_t>(4);
  write_binary_file(dir / "v2.gmm", "mrf3d-gmm", 2, w);
  EXPECT_THROW(read_gaussian_mixture(dir / "v2.gmm"), InputError);
  write_binary_file(dir / "short.gmm", "mrf3d-gmm", 1, w);  // version 1 but the payload ends early
  EXPECT_THROW(read_gaussian_mixture(dir / "short.gmm"), InputError);
  EXPECT_THROW(read_gaussian_mixture(dir / "missing.gmm"), InputError);
  try {
    read_gaussian_mixture(cut);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.gmm"), std::string::npos) << e.what();
  }
}

TEST(ExtractPatches, LayoutDeterminismAndDcRemoval) {
  Eigen::MatrixXf im(12, 9);  // value encodes the position: 100 x + y
  for (int y = 0; y < 12; ++y)
    for (int x = 0; x < 9; ++x) im(y, x) = 100.0f * x + y;
  PatchExtraction opt;
  opt.patch_size = 3;
  opt.count = 500;
  opt.remove_dc = false;
  Rng rng(1);
  const Eigen::MatrixXf p = extract_patches({im, Eigen::MatrixXf::Zero(2, 2)}, opt, rng);
  ASSERT_EQ(p.rows(), 9);
  ASSERT_EQ(p.cols(), 500);
  std::vector<int> seen(10 * 7, 0);
  for (int j = 0; j < 500; ++j) {
    const int x0 = static_cast<int>(p(0, j)) / 100, y0 = static_cast<int>(p(0, j)) % 100;
    ASSERT_LE(x0, 6);
    ASSERT_LE(y0, 9);
    ++seen[x0 * 10 + y0];
    for (int dx = 0; dx < 3; ++dx)
      for (int dy = 0; dy < 3; ++dy) ASSERT_EQ(p(dx * 3 + dy, j), im(y0 + dy, x0 + dx)) << "column-major patch";
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 0), 0) << "500 draws over 70 positions reach them all";
  Rng again(1);
  EXPECT_EQ(extract_patches({im, Eigen::MatrixXf::Zero(2, 2)}, opt, again), p);
  opt.remove_dc = true;
  Rng third(1);
  const Eigen::MatrixXf q = extract_patches({im}, opt, third);
  EXPECT_LT(q.colwise().mean().cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_THROW(extract_patches({Eigen::MatrixXf::Zero(2, 2)}, opt, third), Error);
}

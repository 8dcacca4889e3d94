// Patch sub-sampling of indexed EPLL: the strided patch grid, and the extraction, grouped z-step and x-step on it.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>
#include <set>

#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/make_patch_grid.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;

namespace {

Eigen::MatrixXf random_image(int h, int w, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf x(h, w);
  for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = u(rng);
  return x;
}

}  // namespace

// Every pixel lies in at least one patch, for odd and even sides, every stride and offset; stride 1 is every origin.
TEST(PatchGrid, CoversEveryPixelAndStrideOneIsTheFullGrid) {
  for (int n : {8, 9, 13, 16, 17, 31, 128}) {
    const std::vector<int> all = make_patch_origins(n, 8, 1, 0);
    ASSERT_EQ(static_cast<int>(all.size()), n - 7);
    for (int i = 0; i < n - 7; ++i) EXPECT_EQ(all[static_cast<std::size_t>(i)], i);
    for (int s = 1; s <= 4; ++s)
      for (int o = 0; o < s; ++o) {
        const std::vector<int> g = make_patch_origins(n, 8, s, o);
        ASSERT_FALSE(g.empty());
        EXPECT_EQ(g.front(), 0);
        EXPECT_EQ(g.back(), n - 8);
        for (std::size_t i = 1; i < g.size(); ++i) {
          EXPECT_GT(g[i], g[i - 1]);
          EXPECT_LE(g[i] - g[i - 1], s);  // no gap wider than the stride
        }
        for (int c : patch_cover_counts(g, n, 8)) EXPECT_GE(c, 1) << n << " " << s << " " << o;
        // About 1/s of the origins (plus at most the two borders).
        EXPECT_LE(static_cast<int>(g.size()), (n - 8) / s + 3);
      }
  }
  // The offset cycle visits every offset of s = 2 in four iterations, changing both axes first.
  std::set<std::pair<int, int>> seen;
  for (int t = 0; t < 4; ++t) {
    int oy = -1, ox = -1;
    patch_grid_offsets(t, 2, 2, oy, ox);
    seen.insert({oy, ox});
    if (t == 1) {
      EXPECT_EQ(std::make_pair(oy, ox), std::make_pair(1, 1));
    }
  }
  EXPECT_EQ(seen.size(), 4u);
  int oy = -1, ox = -1;
  patch_grid_offsets(3, 1, 2, oy, ox);
  EXPECT_EQ(oy, 0);
  EXPECT_EQ(ox, 1);
  EXPECT_THROW(make_patch_origins(7, 8, 1, 0), Error);
  EXPECT_THROW(make_patch_origins(20, 8, 2, 2), Error);
  EXPECT_THROW(make_patch_origins(20, 8, 0, 0), Error);
}

// The x-step on a strided grid is the minimiser of its energy, solved here by the dense normal equations built from
// the grid's patches one by one; on the full grid with weight 1 it is the x-step of every patch, bit for bit.
TEST(PatchGrid, StridedXStepEqualsDirectMinimisation) {
  const int h = 19, w = 15, p = 4;
  const Eigen::MatrixXf y = random_image(h, w, 4);
  const double lambda = 3.0, beta = 7.0;
  for (int s : {2, 3}) {
    const PatchGrid grid = make_patch_grid(h, w, p, s, s, 1, s - 1);
    const double weight = double(s) * s;
    // Exact-count form: λ/2‖y − x‖² + wβ/2 Σ_{i∈grid} ‖P_i x − z_i‖², arbitrary z_i.
    Eigen::MatrixXd normal = lambda * Eigen::MatrixXd::Identity(h * w, h * w);
    Eigen::VectorXd rhs = lambda * y.cast<double>().reshaped();
    Eigen::MatrixXf sum = Eigen::MatrixXf::Zero(h, w);
    Eigen::MatrixXd count = Eigen::MatrixXd::Zero(h, w);
    Rng rng(8 + s);
    std::normal_distribution<float> n01;
    for (int x0 : grid.xs)
      for (int y0 : grid.ys)
        for (int dx = 0; dx < p; ++dx)
          for (int dy = 0; dy < p; ++dy) {
            const float z = n01(rng);
            const int j = (x0 + dx) * h + (y0 + dy);
            normal(j, j) += weight * beta;
            rhs(j) += weight * beta * z;
            sum(y0 + dy, x0 + dx) += z;
            count(y0 + dy, x0 + dx) += 1;
          }
    const Eigen::VectorXd direct = normal.ldlt().solve(rhs);
    const Eigen::MatrixXf x = epll_x_step(y, sum, grid, lambda, beta, p, true, weight);
    EXPECT_LT((x.cast<double>().reshaped() - direct).cwiseAbs().maxCoeff(), 1e-5) << "s " << s;
    // Zoran–Weiss form: λ/2‖y − x‖² + p²β/2 Σ_j (x_j − a_j)², a_j the mean of the grid's estimates of pixel j.
    const Eigen::MatrixXf zw = epll_x_step(y, sum, grid, lambda, beta, p, false, weight);
    EXPECT_EQ(zw, epll_x_step(y, sum, grid, lambda, beta, p, false, 1.0));  // the weight plays no part
    for (int xx = 0; xx < w; ++xx)
      for (int yy = 0; yy < h; ++yy) {
        ASSERT_GE(count(yy, xx), 1);
        const double a = sum(yy, xx) / count(yy, xx);
        const double want = (lambda * y(yy, xx) + beta * p * p * a) / (lambda + beta * p * p);
        EXPECT_NEAR(zw(yy, xx), want, 1e-5) << yy << "," << xx;
      }
  }
  // Full grid, weight 1: the x-step of every patch, bit for bit, in both forms.
  const Eigen::MatrixXf sum = 10.0f * random_image(h, w, 6);
  for (bool exact : {true, false})
    EXPECT_EQ(epll_x_step(y, sum, make_patch_grid(h, w, p), lambda, beta, p, exact, 1.0),
              epll_x_step(y, sum, lambda, beta, p, exact));
  // A grid that leaves a pixel uncovered, or a bad weight, is refused.
  PatchGrid gap = make_patch_grid(h, w, p);
  gap.xs = {0, w - p};  // 15 − 4 = 11: columns 4..10 uncovered
  EXPECT_THROW(epll_x_step(y, sum, gap, lambda, beta, p, false, 1.0), Error);
  EXPECT_THROW(epll_x_step(y, sum, make_patch_grid(h, w, p), lambda, beta, p, true, 0.0), Error);
}

// Extraction and the grouped z-step on a grid: the grid's rows of the full extraction, and the sum of P_iᵀ z_i over
// the grid's patches only; the full grid gives the full-grid functions' output bit for bit.
TEST(PatchGrid, GridZStepSumsTheGridsPatches) {
  const int h = 21, w = 18, p = 4, d = 16;
  std::vector<Eigen::MatrixXd> covs;
  Rng rng(3);
  std::normal_distribution<double> n01;
  for (int k = 0; k < 3; ++k) {
    Eigen::MatrixXd a(d, d);
    for (Eigen::Index i = 0; i < a.size(); ++i) a(i) = n01(rng);
    covs.push_back(a * a.transpose() / d + 1e-3 * Eigen::MatrixXd::Identity(d, d));
  }
  const GaussianMixture g = make_gaussian_mixture(Eigen::VectorXd::Ones(3), covs, "t");
  const Eigen::MatrixXf x = random_image(h, w, 5);
  const WienerBank bank = prepare_wiener_bank(g, 50.0, {}, 0.0);
  RowMatrixXf all, patches;
  Eigen::VectorXf all_means, means;
  extract_grid_patches(x, p, all, all_means);
  const int ny = h - p + 1;
  const PatchGrid grid = make_patch_grid(h, w, p, 2, 3, 1, 2);
  extract_grid_patches(x, p, grid, patches, means);
  ASSERT_EQ(patches.rows(), grid.size());
  std::vector<std::int32_t> given(static_cast<std::size_t>(grid.size()));
  std::uniform_int_distribution<int> pick(0, 2);
  for (auto& k : given) k = pick(rng);
  Eigen::MatrixXf want = Eigen::MatrixXf::Zero(h, w);
  const std::size_t gy = grid.ys.size();
  for (std::size_t ix = 0; ix < grid.xs.size(); ++ix)
    for (std::size_t iy = 0; iy < gy; ++iy) {
      const Eigen::Index i = Eigen::Index(ix * gy + iy), f = Eigen::Index{grid.xs[ix]} * ny + grid.ys[iy];
      EXPECT_EQ(patches.row(i), all.row(f));
      EXPECT_EQ(means(i), all_means(f));
      const Eigen::VectorXf z = bank.full[static_cast<std::size_t>(given[i])] * all.row(f).transpose();
      for (int dx = 0; dx < p; ++dx)
        for (int dy = 0; dy < p; ++dy) want(grid.ys[iy] + dy, grid.xs[ix] + dx) += z(dx * p + dy) + all_means(f);
    }
  Eigen::MatrixXf got;
  epll_z_step_by_component(h, w, grid, patches, means, given, bank, got);
  EXPECT_LT((got - want).cwiseAbs().maxCoeff(), 1e-4f);
  // Full grid: bit for bit the full-grid z-step.
  std::vector<std::int32_t> every(static_cast<std::size_t>(all.rows()));
  for (auto& k : every) k = pick(rng);
  RowMatrixXf a = all, b = all;
  Eigen::MatrixXf sa, sb;
  epll_z_step_by_component(h, w, a, all_means, every, bank, sa);
  epll_z_step_by_component(h, w, make_patch_grid(h, w, p), b, all_means, every, bank, sb);
  EXPECT_EQ(sa, sb);
  // Origins outside the image or out of order are refused.
  PatchGrid bad = grid;
  bad.xs.back() = w - p + 1;
  EXPECT_THROW(extract_grid_patches(x, p, bad, patches, means), Error);
  bad = grid;
  std::swap(bad.ys[0], bad.ys[1]);
  EXPECT_THROW(extract_grid_patches(x, p, bad, patches, means), Error);
}

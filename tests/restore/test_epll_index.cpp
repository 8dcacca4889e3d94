// The EPLL component index: Algorithm 4 proposer, sparse cost-volume filter, grouped z-step, index files,
// indexed denoising of a real image.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <set>

#include "mrf3d/core/linear_split_tree.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/diagnose_epll_index.h"
#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_denoise_indexed.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/epll_steps.h"
#include "mrf3d/restore/epll_z_step_by_component.h"
#include "mrf3d/restore/extend_shortlist_with_previous_labels.h"
#include "mrf3d/restore/extract_patches.h"
#include "mrf3d/restore/filter_sparse_cost_volume.h"
#include "mrf3d/restore/gmm_split_proposer.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/guided_filter.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/restore/make_patch_grid.h"
#include "mrf3d/restore/rescore_epll_shortlist.h"
#include "mrf3d/restore/score_epll_component.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

using namespace mrf3d;
namespace fs = std::filesystem;

namespace {

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// K elongated zero-mean Gaussians in d dimensions with random, nearly orthogonal principal directions.
GaussianMixture elongated_prior(int k_count, int d, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<double> n01;
  std::vector<Eigen::MatrixXd> covs;
  for (int k = 0; k < k_count; ++k) {
    Eigen::MatrixXd a(d, 2);
    for (int i = 0; i < a.size(); ++i) a(i) = n01(rng);
    a.col(0).normalize();
    a.col(1) = (a.col(1) - a.col(1).dot(a.col(0)) * a.col(0)).normalized();
    covs.push_back(a.col(0) * a.col(0).transpose() * 1.0 + a.col(1) * a.col(1).transpose() * 0.05 +
                   1e-4 * Eigen::MatrixXd::Identity(d, d));
  }
  return make_gaussian_mixture(Eigen::VectorXd::Constant(k_count, 1.0), covs, "test");
}

// n samples of the mixture with their exact dominant component (eq. 5.9 at β) as label.
void sample_mixture(const GaussianMixture& g, double beta, int n, std::uint64_t seed, RowMatrixXf& x,
                    std::vector<std::int32_t>& labels) {
  Rng rng(seed);
  std::normal_distribution<double> n01;
  std::discrete_distribution<int> pick(g.weights.data(), g.weights.data() + g.size());
  const int d = g.dim();
  x.resize(n, d);
  for (int i = 0; i < n; ++i) {
    const int k = pick(rng);
    Eigen::VectorXd z(d);
    for (int j = 0; j < d; ++j) z(j) = n01(rng) * std::sqrt(g.eigenvalues[k](j));
    x.row(i) = (g.eigenvectors[k] * z).cast<float>().transpose();
  }
  const EpllStage stage = prepare_epll_stage(g, beta);
  labels.assign(static_cast<std::size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    float best = -1e30f;
    for (int k = 0; k < g.size(); ++k) {
      const float s = stage.log_norm(k) - 0.5f * (stage.whiten[k] * x.row(i).transpose()).squaredNorm();
      if (s > best) {
        best = s;
        labels[static_cast<std::size_t>(i)] = k;
      }
    }
  }
}

Eigen::MatrixXf test_crop(int side) {
  const Eigen::MatrixXf full = to_grey_image(read_color_image(test::shared_data() / "images/set12/02.png"));
  return full.block(64, 64, side, side);
}

Eigen::MatrixXf with_noise(const Eigen::MatrixXf& clean, float sigma, std::uint64_t seed) {
  Rng rng(seed);
  std::normal_distribution<float> n(0, sigma);
  Eigen::MatrixXf out = clean;
  for (Eigen::Index i = 0; i < out.size(); ++i) out(i) += n(rng);
  return out;
}

}  // namespace

TEST(GmmSplitProposer, TreeIdentifiesWellSeparatedComponents) {
  const int d = 16, k_count = 6;
  const GaussianMixture g = elongated_prior(k_count, d, 3);
  const double beta = 100.0;
  RowMatrixXf x, xt;
  std::vector<std::int32_t> y, yt;
  sample_mixture(g, beta, sanitized() ? 6000 : 30000, 1, x, y);
  sample_mixture(g, beta, 4000, 2, xt, yt);
  const GmmSplitProposer proposer(g, beta);
  LinearSplitTreeOptions opt;
  opt.max_depth = 12;
  opt.gamma = 0.5f;
  opt.min_samples_leaf = 3;
  LinearSplitTree tree;
  Rng rng(5);
  tree.train(x, y, k_count, proposer, opt, rng);
  std::vector<std::int32_t> got(yt.size());
  tree.predict_top1(xt, got);
  int hits = 0;
  for (std::size_t i = 0; i < got.size(); ++i) hits += got[i] == yt[i];
  EXPECT_GT(double(hits) / double(got.size()), 0.95);
}

TEST(GmmSplitProposer, RejectsBadArguments) {
  const GaussianMixture g = elongated_prior(2, 4, 1);
  EXPECT_THROW(GmmSplitProposer(g, 0.0), Error);
  GmmSplitProposerOptions o;
  o.pairs = 0;
  EXPECT_THROW(GmmSplitProposer(g, 1.0, o), Error);
}

TEST(SparseCostVolume, EqualsTheDenseFilter) {
  Rng rng(9);
  std::uniform_real_distribution<float> u(0, 1);
  for (const auto& [h, w, labels, radius] :
       {std::tuple{23, 31, 12, 2}, std::tuple{40, 17, 30, 1}, std::tuple{9, 9, 5, 3}}) {
    RowMatrixXf guide(h, w);
    for (int i = 0; i < guide.size(); ++i) guide(i) = u(rng);
    SparseCostVolume sparse;
    sparse.num_labels = labels;
    sparse.offsets.push_back(0);
    RowMatrixXf dense = RowMatrixXf::Zero(labels, h * w);
    std::uniform_int_distribution<int> pick(0, labels - 1);
    for (int i = 0; i < h * w; ++i) {
      // Spatially coherent labels: a base label per 5×5 block plus a random one.
      const int base = ((i / w) / 5 * 7 + (i % w) / 5) % labels;
      for (int l : {base, pick(rng)}) {
        if (dense(l, i) != 0.0f) continue;
        const float c = -u(rng) - 0.01f;
        dense(l, i) = c;
        sparse.labels.push_back(l);
        sparse.costs.push_back(c);
      }
      sparse.offsets.push_back(static_cast<std::int32_t>(sparse.labels.size()));
    }
    const CostVolumeFilterOptions opt{radius, 1e-2f};
    const CostVolumeLabels a = filter_cost_volume(guide, dense, opt);
    for (int tile : {4, 7, 32}) {
      const CostVolumeLabels b = filter_sparse_cost_volume(guide, sparse, opt, tile);
      EXPECT_EQ(a.labels, b.labels) << h << "x" << w << " tile " << tile;
      EXPECT_LT((a.cost - b.cost).cwiseAbs().maxCoeff(), 1e-5f);
      // A per-tile label cap at least the label count changes nothing; cap 1 leaves one label per tile (or the
      // unlisted fallback), and every label it picks is listed in that pixel's dilated tile.
      const CostVolumeLabels c = filter_sparse_cost_volume(guide, sparse, opt, tile, labels);
      EXPECT_EQ(a.labels, c.labels);
      const CostVolumeLabels one = filter_sparse_cost_volume(guide, sparse, opt, tile, 1);
      for (int ty = 0; ty < h; ty += tile)
        for (int tx = 0; tx < w; tx += tile) {
          std::set<int> seen;
          for (int y = ty; y < std::min(h, ty + tile); ++y)
            for (int x = tx; x < std::min(w, tx + tile); ++x) seen.insert(one.labels(y, x));
          EXPECT_LE(seen.size(), 2u) << "tile " << tile << " at " << tx << "," << ty;
        }
    }
  }
  EXPECT_THROW(filter_sparse_cost_volume(RowMatrixXf::Zero(1, 1), SparseCostVolume{1, {0, 0}, {}, {}}, {}, 32, -1),
               Error);
  SparseCostVolume bad;
  bad.num_labels = 2;
  bad.offsets = {0, 1};
  bad.labels = {5};
  bad.costs = {-1};
  EXPECT_THROW(filter_sparse_cost_volume(RowMatrixXf::Zero(1, 1), bad), Error);
}

TEST(EpllZStepByComponent, EqualsTheBlockedZStepWithGivenComponents) {
  const GaussianMixture g = elongated_prior(5, 16, 4);
  Rng rng(2);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf x(21, 18);
  for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = u(rng);
  const double beta = 50;
  const EpllStage stage = prepare_epll_stage(g, beta);
  std::vector<std::int32_t> given(18 * 15);
  std::uniform_int_distribution<int> pick(0, 4);
  for (auto& k : given) k = pick(rng);
  Eigen::MatrixXf ref, got;
  epll_z_step(x, stage, ref, &given);
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(x, 4, patches, means);
  epll_z_step_by_component(21, 18, patches, means, given, prepare_wiener_bank(g, beta, {}, 0.0), got);
  EXPECT_LT((ref - got).cwiseAbs().maxCoeff(), 1e-5f);
  // Low-rank Wiener filters drop only directions of gain < tolerance.
  extract_grid_patches(x, 4, patches, means);
  epll_z_step_by_component(21, 18, patches, means, given, prepare_wiener_bank(g, beta, {}, 1e-2), got);
  EXPECT_LT((ref - got).cwiseAbs().maxCoeff(), 0.05f);
  std::vector<std::int32_t> bad = given;
  bad[0] = 7;
  extract_grid_patches(x, 4, patches, means);
  EXPECT_THROW(epll_z_step_by_component(21, 18, patches, means, bad, prepare_wiener_bank(g, beta, {}, 0.0), got),
               Error);
}

// 8×8 patches (d = 64): the d×d Wiener filters run the AVX2 + FMA in-place kernel where the CPU has it; it equals
// the portable GEMMs up to float rounding and both equal the blocked z-step with the same components.
TEST(EpllZStepByComponent, Avx2KernelEqualsThePortableGemm) {
  const GaussianMixture g = elongated_prior(6, 64, 5);
  Rng rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  Eigen::MatrixXf x(30, 27);
  for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = u(rng);
  const double beta = 50;
  std::vector<std::int32_t> given(23 * 20);
  std::uniform_int_distribution<int> pick(0, 5);
  for (auto& k : given) k = pick(rng);
  Eigen::MatrixXf ref, portable, fast;
  epll_z_step(x, prepare_epll_stage(g, beta), ref, &given);
  const WienerBank bank = prepare_wiener_bank(g, beta, {}, 0.0);
  const PatchGrid grid = make_patch_grid(30, 27, 8);
  RowMatrixXf patches, filtered;
  Eigen::VectorXf means;
  extract_grid_patches(x, 8, patches, means);
  filtered = patches;
  epll_z_step_by_component(30, 27, grid, filtered, means, given, bank, portable, SimdKernel::kPortable);
  EXPECT_LT((ref - portable).cwiseAbs().maxCoeff(), 1e-4f);
  if (!avx2_fma_supported()) {
    EXPECT_THROW(epll_z_step_by_component(30, 27, grid, filtered, means, given, bank, fast, SimdKernel::kAvx2), Error);
    return;
  }
  const RowMatrixXf portable_patches = filtered;
  filtered = patches;
  epll_z_step_by_component(30, 27, grid, filtered, means, given, bank, fast, SimdKernel::kAvx2);
  EXPECT_LT((portable_patches - filtered).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_LT((portable - fast).cwiseAbs().maxCoeff(), 1e-5f * 64);
  EXPECT_GT((portable_patches - patches).cwiseAbs().maxCoeff(), 0.01f);  // the filter did change the patches
}

// The flat-tail Wiener bank is the exact Wiener filter Σ̃ (Σ̃ + sI)⁻¹ of the flat-tail covariance of
// score_epll_component_flat_tail.h (r exact directions, the rest at their mean, the DC null direction kept out), on
// DC-free patches, in both of its forms (rank-r + identity for 2r < d, one d×d matrix otherwise).
TEST(EpllZStepByComponent, FlatTailWienerIsTheFlatCovariancesFilter) {
  const int p = 4, d = p * p, k_count = 3, h = 13, w = 11;
  const double beta = 30;
  Rng rng(9);
  std::normal_distribution<double> n01;
  const Eigen::MatrixXd centre = Eigen::MatrixXd::Identity(d, d) - Eigen::MatrixXd::Constant(d, d, 1.0 / d);
  std::vector<Eigen::MatrixXd> covs;
  for (int k = 0; k < k_count; ++k) {
    Eigen::MatrixXd a(d, d);
    for (int i = 0; i < a.size(); ++i) a(i) = n01(rng) * std::exp(-0.25 * (i % d));
    covs.push_back(centre * a * a.transpose() * centre / d + 1e-4 * Eigen::MatrixXd::Identity(d, d));
  }
  const GaussianMixture g = make_gaussian_mixture(Eigen::Vector3d(0.5, 0.3, 0.2), covs, "test");
  Eigen::MatrixXf x(h, w);
  for (Eigen::Index i = 0; i < x.size(); ++i) x(i) = static_cast<float>(0.5 + 0.3 * n01(rng));
  RowMatrixXf patches0;
  Eigen::VectorXf means;
  extract_grid_patches(x, p, patches0, means);
  std::vector<std::int32_t> given(static_cast<std::size_t>(patches0.rows()));
  for (std::size_t i = 0; i < given.size(); ++i) given[i] = static_cast<std::int32_t>(i % k_count);
  for (int rank : {1, 5, 12, d - 1}) {
    const WienerBank bank = prepare_wiener_bank(g, beta, {}, 0.0, rank);
    Eigen::MatrixXd want = Eigen::MatrixXd::Zero(h, w);
    for (Eigen::Index i = 0; i < patches0.rows(); ++i) {
      const int k = given[static_cast<std::size_t>(i)];
      Eigen::VectorXd flat = g.eigenvalues[k];
      const int tail = d - 1 - rank;  // the DC direction (index 0) stays exact
      if (tail > 0) flat.segment(1, tail).setConstant(flat.segment(1, tail).mean());
      const Eigen::MatrixXd cov = g.eigenvectors[k] * flat.asDiagonal() * g.eigenvectors[k].transpose();
      // Σ̃ and Σ̃ + sI commute: Σ̃ (Σ̃ + sI)⁻¹ = (Σ̃ + sI)⁻¹ Σ̃.
      const Eigen::MatrixXd filter = (cov + Eigen::MatrixXd::Identity(d, d) / beta).ldlt().solve(cov);
      const Eigen::VectorXd z = filter * patches0.row(i).transpose().cast<double>();
      const Eigen::Index y0 = i % (h - p + 1), x0 = i / (h - p + 1);
      for (int dx = 0; dx < p; ++dx)
        for (int dy = 0; dy < p; ++dy) want(y0 + dy, x0 + dx) += z(dx * p + dy) + means(i);
    }
    RowMatrixXf patches = patches0;
    Eigen::MatrixXf got;
    epll_z_step_by_component(h, w, patches, means, given, bank, got);
    EXPECT_LT((got.cast<double>() - want).cwiseAbs().maxCoeff(), 1e-4) << "rank " << rank;
    for (int k = 0; k < k_count; ++k) EXPECT_EQ(bank.full[k].size() > 0, 2 * rank >= d) << "rank " << rank;
  }
  // No tail left: the full bank.
  RowMatrixXf a = patches0, b = patches0;
  Eigen::MatrixXf sa, sb;
  epll_z_step_by_component(h, w, a, means, given, prepare_wiener_bank(g, beta, {}, 0.0), sa);
  epll_z_step_by_component(h, w, b, means, given, prepare_wiener_bank(g, beta, {}, 0.0, d), sb);
  EXPECT_LT((sa - sb).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_THROW(prepare_wiener_bank(g, beta, {}, 0.0, -1), Error);
}

// The flat-tail score's defining identity: it is log π_k + log N(c; 0, Σ̃_k + sI) (up to the shared −(d/2) log 2π)
// for Σ̃_k = U_r diag(λ_r) U_rᵀ + λ̄_k (I − U_r U_rᵀ), λ̄_k the mean of the other eigenvalues, evaluated here
// directly in double precision. For a prior with a DC null direction (covariances of DC-free data + εI) the DC
// direction keeps its own eigenvalue and λ̄_k averages the rest, on DC-free patches.
TEST(FlatTailScore, EqualsTheGaussianOfTheFlatTailCovariance) {
  const int d = 16, k_count = 3, n = 40;
  const double beta = 30;
  for (bool dc_null : {false, true}) {
    Rng rng(dc_null ? 8 : 7);
    std::normal_distribution<double> n01;
    const Eigen::MatrixXd centre =
        dc_null ? Eigen::MatrixXd(Eigen::MatrixXd::Identity(d, d) - Eigen::MatrixXd::Constant(d, d, 1.0 / d))
                : Eigen::MatrixXd(Eigen::MatrixXd::Identity(d, d));
    std::vector<Eigen::MatrixXd> covs;
    for (int k = 0; k < k_count; ++k) {
      Eigen::MatrixXd a(d, d);
      for (int i = 0; i < a.size(); ++i) a(i) = n01(rng) * std::exp(-0.25 * (i % d));  // a decaying spectrum
      covs.push_back(centre * a * a.transpose() * centre / d + 1e-4 * Eigen::MatrixXd::Identity(d, d));
    }
    const GaussianMixture g = make_gaussian_mixture(Eigen::Vector3d(0.5, 0.3, 0.2), covs, "test");
    Eigen::MatrixXf patches(d, n);
    for (int i = 0; i < patches.size(); ++i) patches(i) = static_cast<float>(0.3 * n01(rng));
    if (dc_null) patches.rowwise() -= patches.colwise().mean();
    const Eigen::RowVectorXf sq = patches.colwise().squaredNorm();
    for (int rank : {1, 5, 12}) {
      const EpllFlatTailStage stage = prepare_epll_flat_tail_stage(g, beta, rank);
      EXPECT_EQ(stage.rank, rank);
      for (int k = 0; k < k_count; ++k) {
        const Eigen::VectorXd& lam = g.eigenvalues[k];
        const Eigen::MatrixXd& u = g.eigenvectors[k];
        const int first = dc_null ? 1 : 0, tail = d - first - rank;
        Eigen::VectorXd flat = lam;
        flat.segment(first, tail).setConstant(lam.segment(first, tail).mean());
        const Eigen::MatrixXd cov = u * flat.asDiagonal() * u.transpose() + Eigen::MatrixXd::Identity(d, d) / beta;
        const Eigen::LDLT<Eigen::MatrixXd> ldlt(cov);
        const double log_det = ldlt.vectorD().array().log().sum();
        Eigen::MatrixXf work;
        Eigen::RowVectorXf scores(n);
        score_epll_component_flat_tail(stage, k, patches, sq, scores, work);
        for (int j = 0; j < n; ++j) {
          const Eigen::VectorXd c = patches.col(j).cast<double>();
          const double want = std::log(g.weights(k)) - 0.5 * log_det - 0.5 * c.dot(ldlt.solve(c));
          EXPECT_NEAR(scores(j), want, 1e-4 * std::max(1.0, std::fabs(want)))
              << "dc_null " << dc_null << " rank " << rank << " k " << k << " patch " << j;
        }
      }
    }
    // No tail left (r = d, or d − 1 beside the DC direction): the exact score of eq. 5.9.
    const EpllStage exact = prepare_epll_stage(g, beta, false);
    const EpllFlatTailStage full = prepare_epll_flat_tail_stage(g, beta, dc_null ? d - 1 : d);
    for (int k = 0; k < k_count; ++k) {
      EXPECT_EQ(full.tail_weight(k), 0.0f);
      Eigen::MatrixXf w1, w2;
      Eigen::RowVectorXf a(n), b(n);
      score_epll_component(exact, k, patches, a, w1);
      score_epll_component_flat_tail(full, k, patches, sq, b, w2);
      EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-3f * std::max(1.0f, a.cwiseAbs().maxCoeff()));
    }
  }
  EXPECT_THROW(prepare_epll_flat_tail_stage(
                   make_gaussian_mixture(Eigen::VectorXd::Ones(1), {Eigen::MatrixXd::Identity(4, 4)}, "t"), 1.0, 5),
               Error);
  EXPECT_THROW(prepare_epll_flat_tail_stage(
                   make_gaussian_mixture(Eigen::VectorXd::Ones(1), {Eigen::MatrixXd::Identity(4, 4)}, "t"), 0.0, 2),
               Error);
}

// The pointer-based kernels (portable, and AVX2 + FMA where the CPU has it) against the block score of the test
// above, on random priors with a DC null direction: d = 64 (an 8×8 patch) and an odd d = 9; ranks 1, 8 and 12 (one
// and two 8-row slabs); patch lists with repeats and lengths not a multiple of 4 (the AVX2 kernel's group). Then
// the shortlist rescoring with either kernel picks the same components.
TEST(FlatTailScore, PointerKernelsEqualTheBlockScore) {
  const bool avx2 = avx2_fma_supported();
  if (!avx2) {
    EXPECT_THROW(score_epll_component_flat_tail({}, 0, nullptr, nullptr, 0, nullptr, SimdKernel::kAvx2), Error);
  }
  for (int d : {64, 9}) {
    const int k_count = 7, n = 50;
    Rng rng(static_cast<std::uint64_t>(d));
    std::normal_distribution<double> n01;
    std::uniform_int_distribution<int> pick(0, k_count - 1), pick_patch(0, n - 1);
    std::vector<Eigen::MatrixXd> covs;
    const Eigen::MatrixXd centre = Eigen::MatrixXd::Identity(d, d) - Eigen::MatrixXd::Constant(d, d, 1.0 / d);
    for (int k = 0; k < k_count; ++k) {
      Eigen::MatrixXd a(d, d);
      for (int i = 0; i < a.size(); ++i) a(i) = n01(rng) * std::exp(-0.15 * (i % d));
      covs.push_back(centre * a * a.transpose() * centre / d + 1e-4 * Eigen::MatrixXd::Identity(d, d));
    }
    const GaussianMixture g = make_gaussian_mixture(Eigen::VectorXd::Constant(k_count, 1.0 / k_count), covs, "t");
    RowMatrixXf patches(n, d);
    for (int i = 0; i < patches.size(); ++i) patches(i) = static_cast<float>(0.3 * n01(rng));
    patches.colwise() -= patches.rowwise().mean();
    const Eigen::MatrixXf block = patches.transpose();
    const Eigen::RowVectorXf sq = block.colwise().squaredNorm();
    for (int rank : {1, 8, 12}) {
      if (rank >= d) continue;
      const EpllFlatTailStage stage = prepare_epll_flat_tail_stage(g, 40.0, rank);
      EXPECT_EQ(stage.lanes, rank <= 8 ? 8 : 16);
      for (int k = 0; k < k_count; ++k) {
        Eigen::MatrixXf work;
        Eigen::RowVectorXf want(n);
        score_epll_component_flat_tail(stage, k, block, sq, want, work);
        for (int count : {1, 3, 4, 11, 24}) {
          std::vector<int> which(static_cast<std::size_t>(count));
          std::vector<const float*> ptr;
          std::vector<float> norms, portable(which.size()), fast(which.size());
          for (int& i : which) {
            i = pick_patch(rng);
            ptr.push_back(block.col(i).data());
            norms.push_back(sq(i));
          }
          score_epll_component_flat_tail(stage, k, ptr.data(), norms.data(), count, portable.data(),
                                         SimdKernel::kPortable);
          if (avx2)
            score_epll_component_flat_tail(stage, k, ptr.data(), norms.data(), count, fast.data(), SimdKernel::kAvx2);
          for (int e = 0; e < count; ++e) {
            const float w = want(which[static_cast<std::size_t>(e)]), tol = 1e-5f * std::max(1.0f, std::fabs(w));
            EXPECT_NEAR(portable[e], w, tol) << "d " << d << " rank " << rank << " k " << k;
            if (avx2) {
              EXPECT_NEAR(fast[e], portable[e], tol) << "d " << d << " rank " << rank << " k " << k;
            }
          }
        }
      }
      // Whole shortlists (a −1 "no candidate" entry and repeats included): both kernels choose alike, and each
      // patch's choice is the best of its listed candidates by the block score.
      const int top = 9;
      std::vector<std::int32_t> cand(static_cast<std::size_t>(n) * top), a, b;
      for (auto& k : cand) k = pick(rng);
      cand[3] = -1;
      rescore_epll_shortlist(patches, cand, top, stage, a, SimdKernel::kPortable);
      for (int i = 0; i < n; ++i) {
        float best = -std::numeric_limits<float>::infinity();
        for (int j = 0; j < top; ++j) {
          const std::int32_t k = cand[static_cast<std::size_t>(i) * top + j];
          if (k < 0) continue;
          Eigen::MatrixXf work;
          Eigen::RowVectorXf one(1);
          score_epll_component_flat_tail(stage, k, block.col(i), sq.segment(i, 1), one, work);
          best = std::max(best, one(0));
        }
        Eigen::MatrixXf work;
        Eigen::RowVectorXf got(1);
        score_epll_component_flat_tail(stage, a[static_cast<std::size_t>(i)], block.col(i), sq.segment(i, 1), got,
                                       work);
        EXPECT_NEAR(got(0), best, 1e-5f * std::max(1.0f, std::fabs(best))) << "d " << d << " patch " << i;
      }
      if (avx2) {
        rescore_epll_shortlist(patches, cand, top, stage, b, SimdKernel::kAvx2);
        EXPECT_EQ(a, b) << "d " << d << " rank " << rank;
      }
      std::fill(cand.begin() + top, cand.begin() + 2 * top, -1);  // patch 1 without a candidate
      EXPECT_THROW(rescore_epll_shortlist(patches, cand, top, stage, a), Error);
    }
  }
}

// One small prior, index and crop shared by the remaining tests.
class EpllIndexFixture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path train_dir = test::shared_data() / "images/train400";
    std::vector<Eigen::MatrixXf> full, train;
    const int n_images = sanitized() ? 4 : 20;
    for (int i = 1; i <= n_images; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "test_%03d.png", i);
      full.push_back(to_grey_image(read_color_image(train_dir / name)));
      if (i <= (sanitized() ? 3 : 8)) train.push_back(full.back().block(40, 40, 64, 64));
    }
    PatchExtraction pe;
    pe.count = sanitized() ? 5000 : 20000;
    Rng rng(1);
    GaussianMixtureTraining gt;
    gt.components = sanitized() ? 5 : 10;
    gt.iterations = sanitized() ? 4 : 15;
    gt.seed = 2;
    prior_ = new GaussianMixture(train_gaussian_mixture(extract_patches(full, pe, rng), gt));
    EpllIndexCollection col;
    col.sigmas = {25.0 / 255};
    col.patches_per_tree = sanitized() ? 4000 : 20000;
    sets_ = new std::vector<EpllIndexTrainingSet>(collect_epll_index_training_sets(train, *prior_, col));
    EpllIndexTraining tr;
    tr.tree.max_depth = 10;
    index_ = new EpllComponentIndex();
    index_->train(*prior_, *sets_, tr);
    train_ = new std::vector<Eigen::MatrixXf>(std::move(train));
  }
  static void TearDownTestSuite() {
    delete prior_;
    delete sets_;
    delete index_;
    delete train_;
  }
  static GaussianMixture* prior_;
  static std::vector<EpllIndexTrainingSet>* sets_;
  static EpllComponentIndex* index_;
  static std::vector<Eigen::MatrixXf>* train_;
};
GaussianMixture* EpllIndexFixture::prior_ = nullptr;
std::vector<EpllIndexTrainingSet>* EpllIndexFixture::sets_ = nullptr;
EpllComponentIndex* EpllIndexFixture::index_ = nullptr;
std::vector<Eigen::MatrixXf>* EpllIndexFixture::train_ = nullptr;

TEST_F(EpllIndexFixture, OneTreePerBetaWithExactLabels) {
  ASSERT_EQ(sets_->size(), 5u);  // the five β of one σ
  EXPECT_EQ(index_->size(), 5);
  for (const auto& s : *sets_) {
    EXPECT_GT(s.labels.size(), 1000u);
    EXPECT_EQ(s.patches.rows(), static_cast<Eigen::Index>(s.labels.size()));
    // Patches are DC-free.
    EXPECT_LT(s.patches.rowwise().sum().cwiseAbs().maxCoeff(), 1e-4f);
  }
  const double b2 = index_->betas()[2];
  EXPECT_EQ(index_->nearest_tree(b2 * 1.1), 2);
  EXPECT_EQ(index_->nearest_tree(1e-9), 0);
  EXPECT_EQ(index_->nearest_tree(1e12), 4);
}

TEST_F(EpllIndexFixture, SaveLoadRoundTripAndBadFiles) {
  const fs::path dir = test::fresh_temp_dir("epll_index");
  const fs::path path = dir / "a.epll-index";
  index_->save(path);
  const EpllComponentIndex back = EpllComponentIndex::load(path, *prior_);
  ASSERT_EQ(back.size(), index_->size());
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(test_crop(32), 8, patches, means);
  for (bool pw : {false, true}) {
    std::vector<std::int32_t> a, b;
    EpllIndexSearch s;
    s.pairwise = pw;
    index_->search(patches, means, 25, 300.0, s, a);
    back.search(patches, means, 25, 300.0, s, b);
    EXPECT_EQ(a, b);
  }
  EXPECT_EQ(default_epll_index_path("x/prior.gmm"), fs::path("x/prior.epll-index"));
  // Another prior: same K and d, other weights.
  GaussianMixture other = *prior_;
  other.weights(0) += 1e-3;
  EXPECT_THROW(EpllComponentIndex::load(path, other), InputError);
  // Truncated and corrupted files.
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  {
    std::ofstream(dir / "t", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    EXPECT_THROW(EpllComponentIndex::load(dir / "t", *prior_), InputError);
  }
  {
    std::string c = bytes;
    c[c.size() - 10] ^= 0x40;
    std::ofstream(dir / "c", std::ios::binary) << c;
    EXPECT_THROW(EpllComponentIndex::load(dir / "c", *prior_), InputError);
  }
  EXPECT_THROW(EpllComponentIndex::load(dir / "missing", *prior_), InputError);
  EXPECT_THROW(EpllComponentIndex().save(dir / "e"), Error);
}

TEST_F(EpllIndexFixture, IndexedDenoisingRaisesPsnr) {
  const Eigen::MatrixXf clean = test_crop(sanitized() ? 48 : 128);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 3);
  const double before = compute_psnr(clean, noisy);
  for (bool pw : {true, false}) {
    IndexedEpllOptions o;
    o.search.pairwise = pw;
    const Eigen::MatrixXf out = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, o);
    EXPECT_GT(compute_psnr(clean, out) - before, 8.0) << "pairwise " << pw;
  }
  const Eigen::MatrixXf exact = epll_denoise(noisy, sigma, *prior_);
  EXPECT_GT(compute_psnr(clean, exact) - before, 8.0);
}

// Patch sub-sampling: stride 1 is the default bit for bit; strides 2, 3 and 1x2 on an odd-sized crop use fewer
// patches, stay deterministic and still denoise (within 1 dB of every patch on this small prior).
TEST_F(EpllIndexFixture, PatchStrideSubsamplesAndStillDenoises) {
  const Eigen::MatrixXf clean =
      test_crop(sanitized() ? 48 : 128).topLeftCorner(sanitized() ? 45 : 121, sanitized() ? 47 : 127);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 4);
  IndexedEpllOptions o;
  o.shortlist = 2;
  EpllDiagnostics d1;
  const Eigen::MatrixXf full = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, o, &d1);
  IndexedEpllOptions one = o;
  one.patch_stride_y = one.patch_stride_x = 1;
  EXPECT_EQ(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, one), full);
  const double psnr_full = compute_psnr(clean, full), before = compute_psnr(clean, noisy);
  for (auto [sy, sx] : {std::pair{2, 2}, std::pair{3, 3}, std::pair{1, 2}}) {
    IndexedEpllOptions s = o;
    s.patch_stride_y = sy;
    s.patch_stride_x = sx;
    EpllDiagnostics ds;
    const Eigen::MatrixXf out = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, s, &ds);
    EXPECT_EQ(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, s), out);
    EXPECT_LT(double(ds.patches), 1.3 * double(d1.patches) / (sy * sx)) << sy << "x" << sx;
    const double psnr = compute_psnr(clean, out);
    EXPECT_GT(psnr - before, 6.0) << sy << "x" << sx;
    EXPECT_GT(psnr, psnr_full - 1.0) << sy << "x" << sx;
  }
  IndexedEpllOptions bad = o;
  bad.patch_stride_x = 0;
  EXPECT_THROW(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, bad), Error);
}

TEST_F(EpllIndexFixture, MethodTableLoadsTheIndexBesideThePrior) {
  const std::filesystem::path dir = test::fresh_temp_dir("epll_methods");
  const std::filesystem::path prior_path = dir / "p.gmm";
  write_gaussian_mixture(prior_path, *prior_);
  const Eigen::MatrixXf clean = test_crop(sanitized() ? 32 : 64);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 5);
  const EpllMethodContext context{.prior = prior_, .prior_path = prior_path};
  EXPECT_THROW(make_epll_denoiser("indexed", context), InputError);  // no index file yet
  try {
    make_epll_selector("indexed", context);
    ADD_FAILURE() << "no index file: expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("mrf3d gmm index"), std::string::npos) << e.what();  // says how to make one
  }
  index_->save(default_epll_index_path(prior_path));
  // indexed-shortlist with m = 1 is the indexed method; with m = K it selects as exact EPLL does.
  {
    EpllMethodContext one = context;
    one.shortlist = 1;
    const Eigen::MatrixXf a = make_epll_denoiser("indexed-shortlist", one)(noisy, sigma, {}, nullptr);
    const Eigen::MatrixXf b = make_epll_denoiser("indexed", context)(noisy, sigma, {}, nullptr);
    EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0f);
    IndexedEpllOptions o;
    o.shortlist = 3;
    o.rescore_rank = kDefaultEpllRescoreRank;  // the method's default rescoring (flat tail since round 2)
    const Eigen::MatrixXf direct = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, o);
    EpllMethodContext three = context;
    three.shortlist = 3;
    EXPECT_EQ(
        (direct - make_epll_denoiser("indexed-shortlist", three)(noisy, sigma, {}, nullptr)).cwiseAbs().maxCoeff(),
        0.0f);
    EXPECT_TRUE(make_epll_selector("indexed-shortlist", three));
    three.shortlist = prior_->size() + 1;
    EXPECT_THROW(make_epll_denoiser("indexed-shortlist", three), UsageError);
    three.shortlist = 0;
    EXPECT_THROW(make_epll_selector("indexed-shortlist", three), UsageError);
  }
  bool listed = false;
  for (const EpllMethod& m : epll_methods()) listed |= m.name == "indexed-shortlist";
  EXPECT_TRUE(listed);
  EXPECT_NE(describe_epll_methods().find("indexed-shortlist"), std::string::npos);
  for (const char* name : {"indexed", "indexed-unary"}) {
    // The table's denoiser is epll_denoise_indexed with the method's pairwise flag.
    IndexedEpllOptions o;
    o.search.pairwise = std::string(name) == "indexed";
    const Eigen::MatrixXf direct = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, o);
    const Eigen::MatrixXf via = make_epll_denoiser(name, context)(noisy, sigma, {}, nullptr);
    EXPECT_EQ((direct - via).cwiseAbs().maxCoeff(), 0.0f) << name;
    EXPECT_TRUE(make_epll_selector(name, context)) << name;
  }
  EXPECT_FALSE(make_epll_selector("exact", context));
  const Eigen::MatrixXf exact = make_epll_denoiser("exact", context)(noisy, sigma, {}, nullptr);
  EXPECT_EQ((exact - epll_denoise(noisy, sigma, *prior_)).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_THROW(find_epll_method("nearest"), UsageError);
}

TEST_F(EpllIndexFixture, DiagnosisBeatsChanceAndGrowsWithDepth) {
  EpllIndexDiagnosis o;
  o.depths = {2, 8};
  o.training_sizes = {500};
  o.patches_per_tree = 10000;  // with 3000 (tried for the sanitizer run) depth 8 overfits and loses to depth 2
  o.training.tree.max_depth = 8;
  o.shortlist_sizes = {2, 3, prior_->size()};
  const std::vector<Eigen::MatrixXf> test{test_crop(32)};
  const std::vector<Eigen::MatrixXf> train(train_->begin(), train_->begin() + 3);
  const EpllIndexDiagnosisTable t = diagnose_epll_index(*prior_, train, test, o);
  ASSERT_EQ(t.rows.size(), 3u);
  EXPECT_EQ(t.test_patches, 25 * 25 * 5);
  // Top-m coverage: at least the top-1 accuracy, growing with m, complete at m = K.
  for (const auto& row : t.rows) {
    ASSERT_EQ(row.coverage_pairwise.size(), 3u);
    ASSERT_EQ(row.coverage_unary.size(), 3u);
    EXPECT_GE(row.coverage_pairwise[0], row.accuracy_pairwise);
    EXPECT_GE(row.coverage_unary[0], row.accuracy_unary);
    EXPECT_GE(row.coverage_pairwise[1], row.coverage_pairwise[0]);
    EXPECT_DOUBLE_EQ(row.coverage_pairwise[2], 1.0);
    EXPECT_DOUBLE_EQ(row.coverage_unary[2], 1.0);
  }
  // Top-3 adds at least 5 points over top-1, or is complete where top-1 leaves less room (with the Zoran–Weiss
  // x-step the sanitizer build's top-1 reached 0.975 on this small problem).
  EXPECT_GE(t.rows[1].coverage_pairwise[1], std::min(1.0, t.rows[1].accuracy_pairwise + 0.05));
  EXPECT_GT(t.rows[1].accuracy_unary, t.rows[0].accuracy_unary);
  EXPECT_GT(t.rows[1].accuracy_unary, 0.4);  // ≤ 10 components: chance ≤ 0.2 by the largest class
  EXPECT_EQ(t.rows[2].training_patches, 500u);
}

// Top-m search: m = 1 is search(); the first of m candidates is search()'s choice; m = K lists every component.
TEST_F(EpllIndexFixture, TopMSearchExtendsTheTopChoice) {
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(test_crop(40), 8, patches, means);
  const int ny = 33, k_count = prior_->size();
  const auto n = static_cast<std::size_t>(patches.rows());
  for (bool pw : {false, true}) {
    EpllIndexSearch s;
    s.pairwise = pw;
    std::vector<std::int32_t> top1, one, four, all;
    index_->search(patches, means, ny, 300.0, s, top1);
    index_->search(patches, means, ny, 300.0, s, 1, one);
    index_->search(patches, means, ny, 300.0, s, 4, four);
    index_->search(patches, means, ny, 300.0, s, k_count, all);
    EXPECT_EQ(one, top1) << "pairwise " << pw;
    ASSERT_EQ(four.size(), 4 * n);
    ASSERT_EQ(all.size(), n * static_cast<std::size_t>(k_count));
    std::size_t differs = 0;
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(four[4 * i], top1[i]);
      // The top-4 list is the prefix of the top-K list; the top-K list is a permutation of 0..K-1.
      for (int j = 0; j < 4; ++j) EXPECT_EQ(four[4 * i + j], all[i * k_count + j]);
      std::set<int> seen(all.begin() + static_cast<std::ptrdiff_t>(i * k_count),
                         all.begin() + static_cast<std::ptrdiff_t>((i + 1) * k_count));
      EXPECT_EQ(seen.size(), static_cast<std::size_t>(k_count));
      EXPECT_EQ(*seen.begin(), 0);
      EXPECT_EQ(*seen.rbegin(), k_count - 1);
      differs += four[4 * i + 1] != four[4 * i];
    }
    EXPECT_EQ(differs, n);  // candidates are distinct
  }
  std::vector<std::int32_t> c;
  EXPECT_THROW(index_->search(patches, means, ny, 300.0, {}, 0, c), Error);
  EXPECT_THROW(index_->search(patches, means, ny, 300.0, {}, k_count + 1, c), Error);
}

// Rescoring: the exact argmax among the candidates; all K candidates (any order) give exact EPLL's k*; one
// candidate is kept as it is.
TEST_F(EpllIndexFixture, ShortlistRescoringMatchesExactSelection) {
  const Eigen::MatrixXf clean = test_crop(sanitized() ? 24 : 40);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 11);
  const int k_count = prior_->size();
  // Every z-step of exact EPLL: its input and the brute-force k*.
  std::vector<Eigen::MatrixXf> inputs;
  std::vector<std::vector<std::int32_t>> exact;
  std::vector<double> betas;
  EpllOptions eo;
  eo.on_z_step = [&](const Eigen::MatrixXf& x, const EpllStage& st, const std::vector<std::int32_t>& k) {
    inputs.push_back(x);
    exact.push_back(k);
    betas.push_back(st.beta);
  };
  const Eigen::MatrixXf exact_out = epll_denoise(noisy, sigma, *prior_, eo);
  ASSERT_EQ(inputs.size(), 5u);
  Rng rng(4);
  for (std::size_t st = 0; st < inputs.size(); ++st) {
    RowMatrixXf patches;
    Eigen::VectorXf means;
    extract_grid_patches(inputs[st], 8, patches, means);
    const auto n = static_cast<std::size_t>(patches.rows());
    const EpllStage stage = prepare_epll_stage(*prior_, betas[st], false);
    EXPECT_TRUE(stage.wiener.empty());
    // All K components, in a shuffled order per patch.
    std::vector<std::int32_t> cand(n * static_cast<std::size_t>(k_count)), chosen;
    for (std::size_t i = 0; i < n; ++i) {
      auto* row = cand.data() + i * static_cast<std::size_t>(k_count);
      std::iota(row, row + k_count, 0);
      std::shuffle(row, row + k_count, rng);
    }
    rescore_epll_shortlist(patches, cand, k_count, stage, chosen);
    EXPECT_EQ(chosen, exact[st]) << "stage " << st;
    // The index's all-K shortlist, pairwise: the same.
    const int ny = static_cast<int>(inputs[st].rows()) - 7;
    index_->search(patches, means, ny, betas[st], {}, k_count, cand);
    rescore_epll_shortlist(patches, cand, k_count, stage, chosen);
    EXPECT_EQ(chosen, exact[st]) << "stage " << st;
    // One candidate: unchanged (−1 entries are skipped).
    std::vector<std::int32_t> one(n), pair(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      one[i] = static_cast<std::int32_t>((i * 7) % static_cast<std::size_t>(k_count));
      pair[2 * i] = -1;
      pair[2 * i + 1] = one[i];
    }
    rescore_epll_shortlist(patches, one, 1, stage, chosen);
    EXPECT_EQ(chosen, one);
    rescore_epll_shortlist(patches, pair, 2, stage, chosen);
    EXPECT_EQ(chosen, one);
    // Two candidates {exact k*, another}: k* wins.
    for (std::size_t i = 0; i < n; ++i) {
      pair[2 * i] = (exact[st][i] + 1) % k_count;
      pair[2 * i + 1] = exact[st][i];
    }
    rescore_epll_shortlist(patches, pair, 2, stage, chosen);
    EXPECT_EQ(chosen, exact[st]);
  }
  // Whole runs: shortlist K selects exactly what exact EPLL selects, at every iteration.
  EpllOptions keep;
  keep.keep_components = true;
  EpllDiagnostics de, di;
  epll_denoise(noisy, sigma, *prior_, keep, &de);
  IndexedEpllOptions io;
  io.shortlist = k_count;
  io.wiener_tolerance = 0;
  const Eigen::MatrixXf all_out = epll_denoise_indexed(noisy, sigma, *prior_, *index_, keep, io, &di);
  EXPECT_EQ(di.components, de.components);
  EXPECT_LT((all_out - exact_out).cwiseAbs().maxCoeff(), 1e-4f);
  // Errors: bad sizes and ids.
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(inputs[0], 8, patches, means);
  const EpllStage stage = prepare_epll_stage(*prior_, betas[0], false);
  std::vector<std::int32_t> chosen, bad(static_cast<std::size_t>(patches.rows()), 0);
  EXPECT_THROW(rescore_epll_shortlist(patches, bad, 2, stage, chosen), Error);
  bad[3] = k_count;
  EXPECT_THROW(rescore_epll_shortlist(patches, bad, 1, stage, chosen), Error);
  bad[3] = -1;
  EXPECT_THROW(rescore_epll_shortlist(patches, bad, 1, stage, chosen), Error);
  EXPECT_THROW(rescore_epll_shortlist(patches, bad, 0, stage, chosen), Error);
  io.shortlist = k_count + 1;
  EXPECT_THROW(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io), Error);
  // The exact z-step refuses a stage without Wiener filters.
  Eigen::MatrixXf sum;
  EXPECT_THROW(epll_z_step(inputs[0], stage, sum), Error);
}

// The sparse filter's top-m: m = 1 equals the winner-take-all filter; m = L lists every label, costs ascending,
// and its order agrees with the dense filtered volume.
TEST(SparseCostVolume, TopLabelsExtendTheWinner) {
  Rng rng(13);
  std::uniform_real_distribution<float> u(0, 1);
  const int h = 19, w = 23, labels = 9;
  RowMatrixXf guide(h, w);
  for (int i = 0; i < guide.size(); ++i) guide(i) = u(rng);
  SparseCostVolume sparse;
  sparse.num_labels = labels;
  sparse.offsets.push_back(0);
  std::uniform_int_distribution<int> pick(0, labels - 1);
  for (int i = 0; i < h * w; ++i) {
    const int a = ((i / w) / 6 + (i % w) / 6) % (labels - 2), b = pick(rng);  // labels L−2, L−1 mostly unlisted
    sparse.labels.push_back(a);
    sparse.costs.push_back(-u(rng) - 0.01f);
    if (b != a) {
      sparse.labels.push_back(b);
      sparse.costs.push_back(-u(rng) - 0.01f);
    }
    sparse.offsets.push_back(static_cast<std::int32_t>(sparse.labels.size()));
  }
  const CostVolumeFilterOptions opt{1, 1e-2f};
  for (int tile : {5, 32}) {
    const CostVolumeLabels win = filter_sparse_cost_volume(guide, sparse, opt, tile);
    const CostVolumeTopLabels one = filter_sparse_cost_volume_top(guide, sparse, opt, tile, 0, 1);
    const CostVolumeTopLabels all = filter_sparse_cost_volume_top(guide, sparse, opt, tile, 0, labels);
    ASSERT_EQ(all.labels.size(), static_cast<std::size_t>(h * w * labels));
    for (int i = 0; i < h * w; ++i) {
      EXPECT_EQ(one.labels[static_cast<std::size_t>(i)], win.labels(i / w, i % w));
      EXPECT_EQ(one.costs[static_cast<std::size_t>(i)], win.cost(i / w, i % w));
      EXPECT_EQ(all.labels[static_cast<std::size_t>(i) * labels], win.labels(i / w, i % w));
      std::set<int> seen;
      for (int j = 0; j < labels; ++j) {
        const std::size_t e = static_cast<std::size_t>(i) * labels + static_cast<std::size_t>(j);
        seen.insert(all.labels[e]);
        if (j > 0) {
          EXPECT_LE(all.costs[e - 1], all.costs[e]);
        }
      }
      EXPECT_EQ(seen.size(), static_cast<std::size_t>(labels));
    }
  }
  EXPECT_THROW(filter_sparse_cost_volume_top(guide, sparse, opt, 32, 0, 0), Error);
  EXPECT_THROW(filter_sparse_cost_volume_top(guide, sparse, opt, 32, 0, labels + 1), Error);
  // A per-tile cap: fewer candidates than m end in −1 / +inf.
  const CostVolumeTopLabels capped = filter_sparse_cost_volume_top(guide, sparse, opt, 32, 1, labels);
  bool padded = false;
  for (std::size_t e = 0; e < capped.labels.size(); ++e)
    if (capped.labels[e] < 0) {
      padded = true;
      EXPECT_TRUE(std::isinf(capped.costs[e]));
    }
  EXPECT_TRUE(padded);
}

// The pixel-wise top-m kernel (radius ≤ 2) against the guided filter run on every dense label slice: slot by slot
// the costs agree with the reference's sorted costs, each listed label's cost is its reference cost (so near-ties
// may swap, nothing else), and no label repeats; border pixels and a 1-pixel-high image included.
TEST(SparseCostVolume, PixelWiseTopEqualsDenseGuidedFilter) {
  Rng rng(21);
  std::uniform_real_distribution<float> u(0, 1);
  for (const auto& [h, w, labels, radius, top] : {std::tuple{21, 26, 40, 1, 6}, std::tuple{17, 12, 25, 2, 8},
                                                  std::tuple{9, 14, 7, 0, 3}, std::tuple{1, 30, 12, 1, 4}}) {
    RowMatrixXf guide(h, w);
    for (int i = 0; i < guide.size(); ++i) guide(i) = u(rng);
    SparseCostVolume sparse;
    sparse.num_labels = labels;
    sparse.offsets.push_back(0);
    RowMatrixXf dense = RowMatrixXf::Zero(labels, h * w);
    std::uniform_int_distribution<int> pick(0, labels - 1), count(0, 4);
    for (int i = 0; i < h * w; ++i) {
      const int base = ((i / w) / 4 * 5 + (i % w) / 4) % labels;  // spatially coherent, like leaf classes
      const int n = count(rng);
      for (int e = 0; e < n; ++e) {
        const int l = e == 0 ? base : pick(rng);
        if (dense(l, i) != 0.0f) continue;
        const float c = -u(rng) - 0.01f;
        dense(l, i) = c;
        sparse.labels.push_back(l);
        sparse.costs.push_back(c);
      }
      sparse.offsets.push_back(static_cast<std::int32_t>(sparse.labels.size()));
    }
    const GuidedFilter filter(guide, radius, 1e-2f);
    RowMatrixXf reference(labels, h * w);
    for (int l = 0; l < labels; ++l) {
      const RowMatrixXf slice = Eigen::Map<const RowMatrixXf>(dense.row(l).data(), h, w);
      const RowMatrixXf q = filter.filter(slice);
      reference.row(l) = Eigen::Map<const Eigen::RowVectorXf>(q.data(), h * w);
    }
    const CostVolumeTopLabels got = filter_sparse_cost_volume_top(guide, sparse, {radius, 1e-2f}, 32, 0, top);
    for (int i = 0; i < h * w; ++i) {
      std::vector<float> sorted(static_cast<std::size_t>(labels));
      for (int l = 0; l < labels; ++l) sorted[static_cast<std::size_t>(l)] = reference(l, i);
      std::sort(sorted.begin(), sorted.end());
      std::set<int> seen;
      for (int s = 0; s < top; ++s) {
        const std::size_t e = static_cast<std::size_t>(i) * top + static_cast<std::size_t>(s);
        const int l = got.labels[e];
        ASSERT_GE(l, 0);
        EXPECT_TRUE(seen.insert(l).second) << "label " << l << " twice at pixel " << i;
        EXPECT_NEAR(got.costs[e], sorted[static_cast<std::size_t>(s)], 1e-5f) << "pixel " << i << " slot " << s;
        EXPECT_NEAR(got.costs[e], reference(l, i), 1e-5f) << "pixel " << i << " slot " << s;
      }
    }
  }
}

// Flat-tail rescoring on the fixture's prior (trained on DC-free patches): with no tail (r = d) it chooses what
// the exact rescoring chooses; with a small rank it still picks mostly the same components, and indexed denoising
// with it raises PSNR as much as the exact shortlist, to within 0.3 dB.
TEST_F(EpllIndexFixture, FlatTailRescoringApproachesExactRescoring) {
  const Eigen::MatrixXf clean = test_crop(sanitized() ? 48 : 96);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 5);
  const int k_count = prior_->size(), d = prior_->dim();
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(noisy, 8, patches, means);
  const auto n = static_cast<std::size_t>(patches.rows());
  std::vector<std::int32_t> cand(n * static_cast<std::size_t>(k_count)), exact, flat;
  for (std::size_t i = 0; i < n; ++i) std::iota(cand.begin() + i * k_count, cand.begin() + (i + 1) * k_count, 0);
  for (double factor : {1.0, 32.0}) {
    const double beta = factor / (double(sigma) * sigma);
    rescore_epll_shortlist(patches, cand, k_count, prepare_epll_stage(*prior_, beta, false), exact);
    rescore_epll_shortlist(patches, cand, k_count, prepare_epll_flat_tail_stage(*prior_, beta, d), flat);
    EXPECT_EQ(flat, exact) << "beta factor " << factor;
    rescore_epll_shortlist(patches, cand, k_count, prepare_epll_flat_tail_stage(*prior_, beta, 16), flat);
    std::size_t same = 0;
    for (std::size_t i = 0; i < n; ++i) same += flat[i] == exact[i];
    EXPECT_GT(double(same) / double(n), 0.7) << "beta factor " << factor;  // measured 0.80 at beta factor 32
  }
  IndexedEpllOptions io;
  io.shortlist = 4;
  const double psnr_exact = compute_psnr(clean, epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io));
  io.rescore_rank = 8;
  const double psnr_flat = compute_psnr(clean, epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io));
  EXPECT_GT(psnr_flat, psnr_exact - 0.3);
  EXPECT_GT(psnr_flat - compute_psnr(clean, noisy), 8.0);
  io.rescore_rank = -1;
  EXPECT_THROW(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io), Error);
  // The flat-tail Wiener z-step (zstep_rank) on top: close to the full filter, still a large gain.
  io.rescore_rank = 8;
  io.zstep_rank = 16;
  const double psnr_zflat = compute_psnr(clean, epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io));
  EXPECT_GT(psnr_zflat, psnr_flat - 0.3);
  EXPECT_GT(psnr_zflat - compute_psnr(clean, noisy), 8.0);
  io.zstep_rank = -1;
  EXPECT_THROW(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, io), Error);
}

// The previous iteration's choices fill the zero-cost tail of the index's shortlist: listed labels first, then the
// previous labels nearest first (duplicates dropped), then the index's fillers, m kept.
TEST(ShortlistExtension, PreviousLabelsFillTheZeroCostTail) {
  const PatchGrid grid{{0, 4}, {0, 4}};                    // 2×2 patches, index ix·2 + iy
  const PatchGrid previous{{1, 5}, {0, 4}};                // nearest previous origin of 0 is 1, of 4 is 5
  const std::vector<std::int32_t> chosen{10, 11, 12, 13};  // previous (iy, ix) = (0,0), (1,0), (0,1), (1,1)
  const std::vector<std::int32_t> index_candidates{3, 4, 0, 1, 5, 6, 7, 8, 0, 1, 2, 3, 11, 0, 1, 2};
  const std::vector<float> costs{-0.5f, -0.2f, 0, 0, -1, -1, -1, -1, 0, 0, 0, 0, -0.9f, 0, 0, 0};
  std::vector<std::int32_t> c = index_candidates;
  extend_shortlist_with_previous_labels(c, costs, 4, grid, previous, chosen, 0, 20);
  EXPECT_EQ(c, (std::vector<std::int32_t>{3, 4, 10, 0, 5, 6, 7, 8, 12, 0, 1, 2, 11, 13, 0, 1}));
  c = index_candidates;
  extend_shortlist_with_previous_labels(c, costs, 4, grid, previous, chosen, 1, 20);
  // Patch 0: its own previous label, then the neighbours at L1 distance 1 (row below, then column right).
  // Patch 3: 13, then 11 (listed already: dropped), 12, then the corner 10.
  EXPECT_EQ(c, (std::vector<std::int32_t>{3, 4, 10, 11, 5, 6, 7, 8, 12, 10, 13, 11, 11, 13, 12, 10}));
  c = index_candidates;
  EXPECT_THROW(extend_shortlist_with_previous_labels(c, costs, 3, grid, previous, chosen, 1, 20), Error);
  EXPECT_THROW(extend_shortlist_with_previous_labels(c, costs, 4, grid, previous, chosen, -1, 20), Error);
  EXPECT_THROW(extend_shortlist_with_previous_labels(c, costs, 4, grid, previous, {10, 11, 12}, 1, 20), Error);
  EXPECT_THROW(extend_shortlist_with_previous_labels(c, costs, 4, grid, previous, {10, 11, 12, 20}, 1, 20), Error);
}

// The flat-tail scan over all K equals the shortlist rescoring with every component listed, on either kernel.
TEST_F(EpllIndexFixture, FlatTailFullScanEqualsTheShortlistOfEveryComponent) {
  const Eigen::MatrixXf noisy = with_noise(test_crop(sanitized() ? 40 : 72), 25.0f / 255, 6);
  RowMatrixXf patches;
  Eigen::VectorXf means;
  extract_grid_patches(noisy, 8, patches, means);
  const int k_count = prior_->size();
  const auto n = static_cast<std::size_t>(patches.rows());
  std::vector<std::int32_t> every(n * static_cast<std::size_t>(k_count)), want, got;
  for (std::size_t i = 0; i < n; ++i) std::iota(every.begin() + i * k_count, every.begin() + (i + 1) * k_count, 0);
  std::vector<SimdKernel> kernels{SimdKernel::kPortable};
  if (avx2_fma_supported()) kernels.push_back(SimdKernel::kAvx2);
  for (int rank : {4, prior_->dim()})
    for (SimdKernel kernel : kernels) {
      const EpllFlatTailStage stage = prepare_epll_flat_tail_stage(*prior_, 200.0, rank);
      rescore_epll_shortlist(patches, every, k_count, stage, want, kernel);
      select_epll_components_flat_tail(patches, stage, got, kernel);
      EXPECT_EQ(got, want) << "rank " << rank;
    }
  RowMatrixXf wrong(3, 10);
  wrong.setZero();
  EXPECT_THROW(select_epll_components_flat_tail(wrong, prepare_epll_flat_tail_stage(*prior_, 200.0, 4), got), Error);
}

// Indexed EPLL's other candidate sources: full scans in every iteration are the shortlist of all K; the previous
// labels only reorder a shortlist that lists every component; on a small shortlist both keep the denoising.
TEST_F(EpllIndexFixture, ShortlistSourcesKeepTheChoiceConsistent) {
  const Eigen::MatrixXf clean = test_crop(sanitized() ? 48 : 96);
  const float sigma = 25.0f / 255;
  const Eigen::MatrixXf noisy = with_noise(clean, sigma, 7);
  const int k_count = prior_->size();
  IndexedEpllOptions all;
  all.shortlist = k_count;
  all.rescore_rank = 8;
  const Eigen::MatrixXf every = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, all);
  IndexedEpllOptions scan = all;
  scan.shortlist = 2;
  scan.full_scan_iterations = 5;  // every iteration of the schedule
  EXPECT_EQ(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, scan), every);
  IndexedEpllOptions reordered = all;
  reordered.previous_label_radius = 2;
  EXPECT_EQ(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, reordered), every);
  // With exact rescoring the full scans score at rank d (the exact score up to rounding): as every component listed.
  IndexedEpllOptions exact_all;
  exact_all.shortlist = k_count;
  IndexedEpllOptions exact_scan = exact_all;
  exact_scan.shortlist = 2;
  exact_scan.full_scan_iterations = 5;
  const Eigen::MatrixXf exact_every = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, exact_all);
  EXPECT_LT((epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, exact_scan) - exact_every).cwiseAbs().maxCoeff(),
            1e-4f);

  IndexedEpllOptions small;
  small.shortlist = 2;
  small.rescore_rank = 8;
  small.patch_stride_y = small.patch_stride_x = 2;
  const double before = compute_psnr(clean, noisy);
  const double plain = compute_psnr(clean, epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, small));
  IndexedEpllOptions sources = small;
  sources.full_scan_iterations = 1;
  sources.previous_label_radius = 2;
  const Eigen::MatrixXf out = epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, sources);
  EXPECT_EQ(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, sources), out);  // deterministic
  const double with_sources = compute_psnr(clean, out);
  EXPECT_GT(with_sources - before, 8.0);
  EXPECT_GT(with_sources, plain - 0.05) << "plain " << plain;
  std::printf(
      "m = 2, stride 2: plain %.3f dB, with full scan + previous labels %.3f dB (exact shortlist of all %.3f)\n", plain,
      with_sources, compute_psnr(clean, every));
  sources.full_scan_iterations = -1;
  EXPECT_THROW(epll_denoise_indexed(noisy, sigma, *prior_, *index_, {}, sources), Error);
}

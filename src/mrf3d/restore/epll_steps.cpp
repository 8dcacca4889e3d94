#include "mrf3d/restore/epll_steps.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>
#include <string>

#include "mrf3d/restore/score_epll_component.h"
#include "mrf3d/restore/simd_kernel.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

constexpr Eigen::Index kBlock = 256;  // patches per matrix product

int patch_size_of(int d) {
  const int p = static_cast<int>(std::lround(std::sqrt(double(d))));
  if (d < 1 || p * p != d)
    throw Error("EPLL: the prior's dimension " + std::to_string(d) + " is not the size of a square patch");
  return p;
}

}  // namespace

EpllStage prepare_epll_stage(const GaussianMixture& gmm, double beta, bool with_wiener) {
  if (!(beta > 0) || !std::isfinite(beta)) throw Error("EPLL: beta must be positive and finite");
  const int k_count = gmm.size(), d = gmm.dim();
  EpllStage stage;
  stage.beta = beta;
  stage.patch_size = patch_size_of(d);
  stage.whiten.resize(k_count);
  if (with_wiener) stage.wiener.resize(k_count);
  stage.log_norm.resize(k_count);
  const double s = 1.0 / beta;
  tbb::parallel_for(0, k_count, [&](int k) {
    const Eigen::VectorXd& lam = gmm.eigenvalues[k];
    const Eigen::MatrixXd& u = gmm.eigenvectors[k];
    const Eigen::ArrayXd shifted = lam.array() + s;
    stage.whiten[k] = (shifted.rsqrt().matrix().asDiagonal() * u.transpose()).cast<float>();
    if (with_wiener)
      stage.wiener[k] = (u * (lam.array() / shifted).matrix().asDiagonal() * u.transpose()).cast<float>();
    stage.log_norm(k) = static_cast<float>(std::log(std::max(gmm.weights(k), 1e-300)) - 0.5 * shifted.log().sum());
  });
  if (with_wiener && avx2_fma_supported()) stage.scan = prepare_epll_flat_tail_stage(gmm, beta, d);
  return stage;
}

void epll_z_step(const Eigen::MatrixXf& x, const EpllStage& stage, Eigen::MatrixXf& patch_sum,
                 const std::vector<std::int32_t>* given, std::vector<std::int32_t>* chosen) {
  const int p = stage.patch_size, d = p * p, k_count = static_cast<int>(stage.whiten.size());
  const int h = static_cast<int>(x.rows()), w = static_cast<int>(x.cols());
  if (p < 1 || k_count < 1) throw Error("EPLL z-step: empty stage");
  if (static_cast<int>(stage.wiener.size()) != k_count)
    throw Error("EPLL z-step: the stage was prepared without Wiener filters");
  if (h < p || w < p)
    throw Error("EPLL z-step: image " + std::to_string(w) + "x" + std::to_string(h) + " is smaller than a patch");
  const int ny = h - p + 1, nx = w - p + 1;
  const std::int64_t n_patches = std::int64_t{ny} * nx;
  if (given && static_cast<std::int64_t>(given->size()) != n_patches)
    throw Error("EPLL z-step: " + std::to_string(given->size()) + " given components for " + std::to_string(n_patches) +
                " patches");
  if (given)
    for (std::int32_t k : *given)
      if (k < 0 || k >= k_count)
        throw Error("EPLL z-step: given component " + std::to_string(k) + " out of range 0-" +
                    std::to_string(k_count - 1));
  patch_sum.setZero(h, w);
  if (chosen) chosen->assign(static_cast<std::size_t>(n_patches), 0);
  const int bands = (nx + p - 1) / p;  // band b: patch columns x0 ∈ [b p, b p + p)

  auto run_band = [&](int band) {
    const int x_begin = band * p, x_end = std::min(nx, x_begin + p);
    const Eigen::Index band_patches = Eigen::Index{x_end - x_begin} * ny;
    Eigen::MatrixXf patches(d, kBlock), y(d, kBlock), z(d, kBlock), gathered(d, kBlock), filtered(d, kBlock);
    Eigen::RowVectorXf mean(kBlock), best(kBlock), score(kBlock);
    std::vector<std::int32_t> label(kBlock);
    std::vector<int> member;
    member.reserve(kBlock);
    // The AVX2 scan (stage.scan): column pointers of the block; its tail weight is 0, so the norms are unused.
    const bool scan = !stage.scan.heads_by_dim.empty();
    std::vector<const float*> columns(scan ? kBlock : 0);
    std::vector<float> zero_norms(scan ? kBlock : 0, 0.0f);
    for (Eigen::Index j0 = 0; j0 < band_patches; j0 += kBlock) {
      const Eigen::Index b = std::min(kBlock, band_patches - j0);
      // Gather the block: patch j ↦ origin (y0, x0) in band order.
      for (Eigen::Index j = 0; j < b; ++j) {
        const int x0 = x_begin + static_cast<int>((j0 + j) / ny), y0 = static_cast<int>((j0 + j) % ny);
        float* col = patches.col(j).data();
        for (int dx = 0; dx < p; ++dx)
          for (int dy = 0; dy < p; ++dy) col[dx * p + dy] = x(y0 + dy, x0 + dx);
      }
      auto block = patches.leftCols(b);
      mean.head(b) = block.colwise().mean();
      block.rowwise() -= mean.head(b);
      // Dominant Gaussian (eq. 5.9): one GEMM per component for the whole block.
      if (given) {
        for (Eigen::Index j = 0; j < b; ++j) {
          const int x0 = x_begin + static_cast<int>((j0 + j) / ny), y0 = static_cast<int>((j0 + j) % ny);
          label[j] = (*given)[static_cast<std::size_t>(std::int64_t{x0} * ny + y0)];
        }
      } else {
        best.head(b).setConstant(-std::numeric_limits<float>::infinity());
        if (scan) {
          for (Eigen::Index j = 0; j < b; ++j) columns[j] = block.col(j).data();
        }
        for (int k = 0; k < k_count; ++k) {
          if (scan)
            score_epll_component_flat_tail(stage.scan, k, columns.data(), zero_norms.data(), static_cast<int>(b),
                                           score.data(), SimdKernel::kAvx2);
          else
            score_epll_component(stage, k, block, score.head(b), y);
          for (Eigen::Index j = 0; j < b; ++j)
            if (score(j) > best(j)) {
              best(j) = score(j);
              label[j] = k;
            }
        }
      }
      // Wiener filter (eq. 5.16), grouped by component so that each group is one matrix product.
      for (int k = 0; k < k_count; ++k) {
        member.clear();
        for (Eigen::Index j = 0; j < b; ++j)
          if (label[j] == k) member.push_back(static_cast<int>(j));
        if (member.empty()) continue;
        const Eigen::Index m = static_cast<Eigen::Index>(member.size());
        for (Eigen::Index i = 0; i < m; ++i) gathered.col(i) = block.col(member[i]);
        filtered.leftCols(m).noalias() = stage.wiener[k] * gathered.leftCols(m);
        for (Eigen::Index i = 0; i < m; ++i) z.col(member[i]) = filtered.col(i);
      }
      // DC back, sum into image space, record the labels.
      for (Eigen::Index j = 0; j < b; ++j) {
        const int x0 = x_begin + static_cast<int>((j0 + j) / ny), y0 = static_cast<int>((j0 + j) % ny);
        const float* col = z.col(j).data();
        const float m = mean(j);
        for (int dx = 0; dx < p; ++dx) {
          float* out = patch_sum.col(x0 + dx).data() + y0;
          for (int dy = 0; dy < p; ++dy) out[dy] += col[dx * p + dy] + m;
        }
        if (chosen) (*chosen)[static_cast<std::size_t>(std::int64_t{x0} * ny + y0)] = label[j];
      }
    }
  };
  // Bands two apart touch disjoint pixel columns: even bands, then odd bands.
  for (int parity = 0; parity < 2; ++parity) {
    const int count = (bands - parity + 1) / 2;
    tbb::parallel_for(0, count, [&](int i) { run_band(2 * i + parity); });
  }
}

Eigen::MatrixXf epll_x_step(const Eigen::MatrixXf& noisy, const Eigen::MatrixXf& patch_sum, double lambda, double beta,
                            int patch_size, bool exact_count) {
  const int h = static_cast<int>(noisy.rows()), w = static_cast<int>(noisy.cols()), p = patch_size;
  if (h < p || w < p || p < 1) throw Error("EPLL x-step: image smaller than a patch");
  return epll_x_step(noisy, patch_sum, make_patch_grid(h, w, p), lambda, beta, p, exact_count, 1.0);
}

Eigen::MatrixXf epll_x_step(const Eigen::MatrixXf& noisy, const Eigen::MatrixXf& patch_sum, const PatchGrid& grid,
                            double lambda, double beta, int patch_size, bool exact_count, double patch_weight) {
  const int h = static_cast<int>(noisy.rows()), w = static_cast<int>(noisy.cols()), p = patch_size;
  if (patch_sum.rows() != h || patch_sum.cols() != w) throw Error("EPLL x-step: patch sum size differs from the image");
  if (h < p || w < p || p < 1) throw Error("EPLL x-step: image smaller than a patch");
  if (!(lambda > 0) || !(beta >= 0)) throw Error("EPLL x-step: need lambda > 0 and beta >= 0");
  if (!(patch_weight > 0) || !std::isfinite(patch_weight)) throw Error("EPLL x-step: patch weight must be positive");
  const std::vector<int> cy = patch_cover_counts(grid.ys, h, p), cxs = patch_cover_counts(grid.xs, w, p);
  for (int c : cy)
    if (c == 0) throw Error("EPLL x-step: the patch grid leaves a row uncovered");
  for (int c : cxs)
    if (c == 0) throw Error("EPLL x-step: the patch grid leaves a column uncovered");
  Eigen::MatrixXf out(h, w);
  const float l = static_cast<float>(lambda), full = static_cast<float>(p * p);
  const float bt = static_cast<float>(exact_count ? beta * patch_weight : beta);
  tbb::parallel_for(0, w, [&](int xx) {
    const float cx = static_cast<float>(cxs[static_cast<std::size_t>(xx)]);
    for (int yy = 0; yy < h; ++yy) {
      const float c = cx * static_cast<float>(cy[static_cast<std::size_t>(yy)]);
      out(yy, xx) = exact_count ? (l * noisy(yy, xx) + bt * patch_sum(yy, xx)) / (l + bt * c)
                                : (l * noisy(yy, xx) + bt * full * (patch_sum(yy, xx) / c)) / (l + bt * full);
    }
  });
  return out;
}

}  // namespace mrf3d

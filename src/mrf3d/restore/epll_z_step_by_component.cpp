#include "mrf3d/restore/epll_z_step_by_component.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <string>

#include "mrf3d/restore/group_by_component.h"
#include "mrf3d/util/error.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace mrf3d {

namespace {
constexpr int kBlock = 256;             // patches per matrix product
constexpr Eigen::Index kChunk = 16384;  // patches filtered together (4 MB at d = 64)

// Origins ascending and inside the image (a patch fits at each).
void check_grid(const PatchGrid& grid, int h, int w, int p) {
  auto ok = [p](const std::vector<int>& o, int n) {
    if (o.empty()) return false;
    for (std::size_t i = 0; i < o.size(); ++i)
      if (o[i] < 0 || o[i] > n - p || (i > 0 && o[i] <= o[i - 1])) return false;
    return true;
  };
  if (!ok(grid.ys, h) || !ok(grid.xs, w))
    throw Error("EPLL patch grid: origins must be ascending and leave a whole patch inside the image");
}

#if defined(__x86_64__)
// c ← W c for the listed 64-value patches, in place (W: 64×64 column-major): c's 64 outputs in 8 ymm
// accumulators, W c = Σ_i c_i W.col(i) with c_i broadcast. No gather or scatter; W (16 KB) stays in L1.
__attribute__((target("avx2,fma"))) void wiener_in_place_avx2_64(const float* w, float* patches,
                                                                 const std::int32_t* idx, int count) {
  for (int j = 0; j < count; ++j) {
    float* c = patches + static_cast<std::ptrdiff_t>(idx[j]) * 64;
    __m256 o0 = _mm256_setzero_ps(), o1 = o0, o2 = o0, o3 = o0, o4 = o0, o5 = o0, o6 = o0, o7 = o0;
    for (int i = 0; i < 64; ++i) {
      const __m256 x = _mm256_broadcast_ss(c + i);
      const float* col = w + i * 64;
      o0 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col), o0);
      o1 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 8), o1);
      o2 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 16), o2);
      o3 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 24), o3);
      o4 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 32), o4);
      o5 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 40), o5);
      o6 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 48), o6);
      o7 = _mm256_fmadd_ps(x, _mm256_loadu_ps(col + 56), o7);
    }
    _mm256_storeu_ps(c, o0);
    _mm256_storeu_ps(c + 8, o1);
    _mm256_storeu_ps(c + 16, o2);
    _mm256_storeu_ps(c + 24, o3);
    _mm256_storeu_ps(c + 32, o4);
    _mm256_storeu_ps(c + 40, o5);
    _mm256_storeu_ps(c + 48, o6);
    _mm256_storeu_ps(c + 56, o7);
  }
}
#endif
}  // namespace

void extract_grid_patches(const Eigen::MatrixXf& x, int p, RowMatrixXf& patches, Eigen::VectorXf& means) {
  const int h = static_cast<int>(x.rows()), w = static_cast<int>(x.cols());
  if (p < 1 || h < p || w < p)
    throw Error("extract_grid_patches: image " + std::to_string(w) + "x" + std::to_string(h) + " is smaller than a " +
                std::to_string(p) + "x" + std::to_string(p) + " patch");
  extract_grid_patches(x, p, make_patch_grid(h, w, p), patches, means);
}

void extract_grid_patches(const Eigen::MatrixXf& x, int p, const PatchGrid& grid, RowMatrixXf& patches,
                          Eigen::VectorXf& means) {
  const int h = static_cast<int>(x.rows()), w = static_cast<int>(x.cols());
  if (p < 1 || h < p || w < p)
    throw Error("extract_grid_patches: image " + std::to_string(w) + "x" + std::to_string(h) + " is smaller than a " +
                std::to_string(p) + "x" + std::to_string(p) + " patch");
  check_grid(grid, h, w, p);
  const int ny = static_cast<int>(grid.ys.size()), nx = static_cast<int>(grid.xs.size()), d = p * p;
  patches.resize(Eigen::Index{ny} * nx, d);
  means.resize(patches.rows());
  const float inv_d = 1.0f / static_cast<float>(d);
  tbb::parallel_for(tbb::blocked_range<int>(0, nx, 4), [&](const tbb::blocked_range<int>& range) {
    for (int ix = range.begin(); ix < range.end(); ++ix) {
      const int x0 = grid.xs[static_cast<std::size_t>(ix)];
      for (int iy = 0; iy < ny; ++iy) {
        const int y0 = grid.ys[static_cast<std::size_t>(iy)];
        const Eigen::Index i = Eigen::Index{ix} * ny + iy;
        float* row = patches.data() + i * d;
        float sum = 0.0f;
        for (int dx = 0; dx < p; ++dx) {
          const float* src = x.col(x0 + dx).data() + y0;
          for (int dy = 0; dy < p; ++dy) {
            row[dx * p + dy] = src[dy];
            sum += src[dy];
          }
        }
        const float m = sum * inv_d;
        for (int j = 0; j < d; ++j) row[j] -= m;
        means(i) = m;
      }
    }
  });
}

namespace {

// U diag(g) Uᵀ for gains g ≥ 0 as the symmetric rank-r update (U diag(√g))(U diag(√g))ᵀ: half the flops of the
// general product (200 filters of 64×64: 3.2 instead of 4.9 ms per β on one core), equal up to float rounding.
Eigen::MatrixXf symmetric_filter(const Eigen::MatrixXf& u, const Eigen::VectorXf& g) {
  if ((g.array() < 0).any()) return u * g.asDiagonal() * u.transpose();
  const Eigen::MatrixXf v = u * g.cwiseSqrt().asDiagonal();
  Eigen::MatrixXf full = Eigen::MatrixXf::Zero(u.rows(), u.rows());
  full.selfadjointView<Eigen::Lower>().rankUpdate(v);
  full.triangularView<Eigen::StrictlyUpper>() = full.transpose();
  return full;
}

}  // namespace

WienerBank prepare_wiener_bank(const GaussianMixture& gmm, double beta, const std::vector<std::uint8_t>& used,
                               double tolerance, int flat_tail_rank) {
  if (!(beta > 0) || !std::isfinite(beta)) throw Error("Wiener bank: beta must be positive and finite");
  if (!(tolerance >= 0)) throw Error("Wiener bank: tolerance must be >= 0");
  if (flat_tail_rank < 0) throw Error("Wiener bank: flat-tail rank must be >= 0");
  const int k_count = gmm.size(), d = gmm.dim();
  if (!used.empty() && static_cast<int>(used.size()) != k_count)
    throw Error("Wiener bank: " + std::to_string(used.size()) + " flags for " + std::to_string(k_count) +
                " components");
  WienerBank bank;
  bank.beta = beta;
  bank.full.resize(k_count);
  bank.basis.resize(k_count);
  bank.scaled.resize(k_count);
  bank.tail_gain.assign(static_cast<std::size_t>(k_count), 0.0f);
  const double s = 1.0 / beta, inv_sqrt_d = 1.0 / std::sqrt(double(d));
  tbb::parallel_for(0, k_count, [&](int k) {
    if (!used.empty() && !used[static_cast<std::size_t>(k)]) return;
    const Eigen::VectorXd& lam = gmm.eigenvalues[k];  // ascending
    const Eigen::ArrayXd g = lam.array() / (lam.array() + s);
    int r = d;
    if (tolerance > 0) {
      r = 0;
      while (r < d && g(d - 1 - r) >= tolerance) ++r;
    }
    if (flat_tail_rank > 0 && flat_tail_rank < r) {
      // The tail as in prepare_epll_flat_tail_stage: directions first .. d − r_h − 1 at their mean eigenvalue.
      const bool dc_null = d > 1 && std::fabs(gmm.eigenvectors[k].col(0).sum() * inv_sqrt_d) > 0.999;
      const int first = dc_null ? 1 : 0;
      const int rh = std::min(flat_tail_rank, d - first), tail = d - first - rh;
      if (tail > 0) {
        const double mean = lam.segment(first, tail).mean(), gt = mean / (mean + s);
        const Eigen::MatrixXf u = gmm.eigenvectors[k].rightCols(rh).cast<float>();
        const Eigen::VectorXf gh = (g.tail(rh) - gt).matrix().cast<float>();
        if (2 * rh < d) {
          bank.basis[k] = u;
          bank.scaled[k] = gh.asDiagonal() * u.transpose();
          bank.tail_gain[static_cast<std::size_t>(k)] = static_cast<float>(gt);
        } else {  // one d×d product is cheaper
          bank.full[k] = symmetric_filter(u, gh);
          bank.full[k].diagonal().array() += static_cast<float>(gt);
        }
        return;
      }
    }
    const Eigen::MatrixXf u = gmm.eigenvectors[k].rightCols(r).cast<float>();
    const Eigen::VectorXf gr = g.tail(r).matrix().cast<float>();
    if (2 * r < d) {
      bank.basis[k] = u;
      bank.scaled[k] = gr.asDiagonal() * u.transpose();
      if (r == 0) {  // keep a valid (zero) product
        bank.basis[k] = Eigen::MatrixXf::Zero(d, 1);
        bank.scaled[k] = Eigen::MatrixXf::Zero(1, d);
      }
    } else {
      bank.full[k] = symmetric_filter(u, gr);
    }
  });
  return bank;
}

void epll_z_step_by_component(int height, int width, RowMatrixXf& patches, const Eigen::VectorXf& means,
                              const std::vector<std::int32_t>& components, const WienerBank& bank,
                              Eigen::MatrixXf& patch_sum) {
  const int d = static_cast<int>(patches.cols());
  const int p = static_cast<int>(std::lround(std::sqrt(double(d))));
  if (p * p != d || height < p || width < p) throw Error("EPLL z-step: patch size does not match the image");
  epll_z_step_by_component(height, width, make_patch_grid(height, width, p), patches, means, components, bank,
                           patch_sum);
}

void epll_z_step_by_component(int height, int width, const PatchGrid& grid, RowMatrixXf& patches,
                              const Eigen::VectorXf& means, const std::vector<std::int32_t>& components,
                              const WienerBank& bank, Eigen::MatrixXf& patch_sum, SimdKernel kernel) {
  const int k_count = static_cast<int>(bank.full.size());
  const int d = static_cast<int>(patches.cols());
  const int p = static_cast<int>(std::lround(std::sqrt(double(d))));
  if (p * p != d || height < p || width < p) throw Error("EPLL z-step: patch size does not match the image");
  check_grid(grid, height, width, p);
  const int ny = static_cast<int>(grid.ys.size()), nx = static_cast<int>(grid.xs.size());
  const Eigen::Index n = Eigen::Index{ny} * nx;
  if (patches.rows() != n || means.size() != n || static_cast<Eigen::Index>(components.size()) != n)
    throw Error("EPLL z-step: " + std::to_string(patches.rows()) + " patches, " + std::to_string(means.size()) +
                " means and " + std::to_string(components.size()) + " components for " + std::to_string(n) +
                " patch positions");
  for (std::int32_t k : components)
    if (k < 0 || k >= k_count)
      throw Error("EPLL z-step: component " + std::to_string(k) + " out of range 0-" + std::to_string(k_count - 1));
  {
    std::vector<std::uint8_t> in_use(static_cast<std::size_t>(k_count), 0);
    for (std::int32_t k : components) in_use[static_cast<std::size_t>(k)] = 1;
    for (int k = 0; k < k_count; ++k)
      if (in_use[static_cast<std::size_t>(k)] && bank.full[k].size() == 0 && bank.basis[k].size() == 0)
        throw Error("EPLL z-step: component " + std::to_string(k) + " has no prepared Wiener filter");
  }
  // Chunks of kChunk patches (cache-resident while gathered and written back), chunks in parallel; inside a chunk
  // the patches are counting-sorted by component and filtered in blocks of at most kBlock (one GEMM each), or,
  // for a d×d filter of 8×8 patches on an AVX2 CPU, in place one patch at a time (wiener_in_place_avx2_64).
  const bool avx2 = use_avx2_kernel(kernel) && d == 64;
  const Eigen::Index chunks = (n + kChunk - 1) / kChunk;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, chunks, 1), [&](const tbb::blocked_range<Eigen::Index>& cr) {
    Eigen::MatrixXf in(d, kBlock), out(d, kBlock), mid;
    std::vector<std::int32_t> begin(static_cast<std::size_t>(k_count) + 1), fill, order;
    for (Eigen::Index c = cr.begin(); c < cr.end(); ++c) {
      const Eigen::Index i0 = c * kChunk, i1 = std::min(n, i0 + kChunk);
      group_by_component(components, static_cast<std::size_t>(i0), static_cast<std::size_t>(i1), k_count, begin, fill,
                         order);
      for (int k = 0; k < k_count; ++k) {
        const auto kk = static_cast<std::size_t>(k);
#if defined(__x86_64__)
        if (avx2 && bank.full[kk].size() > 0) {
          wiener_in_place_avx2_64(bank.full[kk].data(), patches.data(), order.data() + begin[kk],
                                  begin[kk + 1] - begin[kk]);
          continue;
        }
#endif
        for (std::int32_t b0 = begin[kk]; b0 < begin[kk + 1]; b0 += kBlock) {
          const int count = std::min<std::int32_t>(kBlock, begin[kk + 1] - b0);
          const std::int32_t* idx = order.data() + b0;
          for (int j = 0; j < count; ++j)
            std::memcpy(in.col(j).data(), patches.data() + Eigen::Index{idx[j]} * d, sizeof(float) * d);
          if (bank.full[kk].size() > 0) {
            out.leftCols(count).noalias() = bank.full[kk] * in.leftCols(count);
          } else {
            mid.noalias() = bank.scaled[kk] * in.leftCols(count);
            out.leftCols(count).noalias() = bank.basis[kk] * mid;
            if (bank.tail_gain[kk] != 0.0f) out.leftCols(count) += bank.tail_gain[kk] * in.leftCols(count);
          }
          for (int j = 0; j < count; ++j)
            std::memcpy(patches.data() + Eigen::Index{idx[j]} * d, out.col(j).data(), sizeof(float) * d);
        }
      }
    }
  });
  // Sum back: bands of patches whose origins x0 lie in [band·p, band·p + p), bands two apart at once (disjoint
  // pixel columns), fixed order inside.
  patch_sum.setZero(height, width);
  const int bands = (width - p) / p + 1;
  std::vector<int> band_begin(static_cast<std::size_t>(bands) + 1, nx);
  for (int ix = nx - 1; ix >= 0; --ix) band_begin[static_cast<std::size_t>(grid.xs[ix] / p)] = ix;
  for (int b = bands - 1; b >= 0; --b)
    band_begin[static_cast<std::size_t>(b)] =
        std::min(band_begin[static_cast<std::size_t>(b)], band_begin[static_cast<std::size_t>(b) + 1]);
  for (int parity = 0; parity < 2; ++parity) {
    const int count = (bands - parity + 1) / 2;
    tbb::parallel_for(0, count, [&](int bi) {
      const int band = 2 * bi + parity;
      for (int ix = band_begin[static_cast<std::size_t>(band)]; ix < band_begin[static_cast<std::size_t>(band) + 1];
           ++ix)
        for (int iy = 0; iy < ny; ++iy) {
          const int x0 = grid.xs[static_cast<std::size_t>(ix)], y0 = grid.ys[static_cast<std::size_t>(iy)];
          const Eigen::Index i = Eigen::Index{ix} * ny + iy;
          const float* z = patches.data() + i * d;
          const float m = means(i);
          for (int dx = 0; dx < p; ++dx) {
            float* dst = patch_sum.col(x0 + dx).data() + y0;
            for (int dy = 0; dy < p; ++dy) dst[dy] += z[dx * p + dy] + m;
          }
        }
    });
  }
}

}  // namespace mrf3d

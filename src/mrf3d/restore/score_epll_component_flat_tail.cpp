#include "mrf3d/restore/score_epll_component_flat_tail.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "mrf3d/util/error.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace mrf3d {

namespace {

// scores[e] from ‖head_k c‖² (q) and ‖c‖² (cc).
inline float flat_tail_score(const EpllFlatTailStage& stage, int k, float q, float cc) {
  return stage.log_norm(k) - 0.5f * (stage.head_sign(k) * q + stage.tail_weight(k) * cc);
}

// Portable: 4 float lanes (GCC / Clang vector extension: SSE / NEON, scalar code elsewhere), four patches at a time
// for independent accumulators (the SSE2 build has no FMA; a single patch's chain was latency-bound).
using Lanes4 = float __attribute__((vector_size(16)));

inline Lanes4 load4(const float* p) {
  Lanes4 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline float sum_squares(Lanes4 a, Lanes4 b) {
  const Lanes4 q = a * a + b * b;
  return (q[0] + q[1]) + (q[2] + q[3]);
}

void patches_portable(const EpllFlatTailStage& stage, int k, const float* const* patches, const float* squared_norms,
                      int count, float* scores) {
  const int d = static_cast<int>(stage.head[0].cols()), lanes = stage.lanes;
  const float* h = stage.heads_by_dim.data() + static_cast<std::size_t>(k) * static_cast<std::size_t>(d) * lanes;
  int e = 0;
  for (; e + 4 <= count; e += 4) {
    const float *c0 = patches[e], *c1 = patches[e + 1], *c2 = patches[e + 2], *c3 = patches[e + 3];
    float q[4] = {0, 0, 0, 0};
    for (int s = 0; s < lanes; s += 8) {
      const Lanes4 zero = {0, 0, 0, 0};
      Lanes4 a0 = zero, b0 = zero, a1 = zero, b1 = zero, a2 = zero, b2 = zero, a3 = zero, b3 = zero;
      for (int i = 0; i < d; ++i) {
        const float* row = h + static_cast<std::size_t>(i) * lanes + s;
        const Lanes4 lo = load4(row), hi = load4(row + 4);
        a0 += c0[i] * lo;
        b0 += c0[i] * hi;
        a1 += c1[i] * lo;
        b1 += c1[i] * hi;
        a2 += c2[i] * lo;
        b2 += c2[i] * hi;
        a3 += c3[i] * lo;
        b3 += c3[i] * hi;
      }
      q[0] += sum_squares(a0, b0);
      q[1] += sum_squares(a1, b1);
      q[2] += sum_squares(a2, b2);
      q[3] += sum_squares(a3, b3);
    }
    for (int j = 0; j < 4; ++j) scores[e + j] = flat_tail_score(stage, k, q[j], squared_norms[e + j]);
  }
  for (; e < count; ++e) {
    const float* c = patches[e];
    float q = 0;
    for (int s = 0; s < lanes; s += 8) {
      Lanes4 a = {0, 0, 0, 0}, b = a;
      for (int i = 0; i < d; ++i) {
        const float* row = h + static_cast<std::size_t>(i) * lanes + s;
        a += c[i] * load4(row);
        b += c[i] * load4(row + 4);
      }
      q += sum_squares(a, b);
    }
    scores[e] = flat_tail_score(stage, k, q, squared_norms[e]);
  }
}

#if defined(__x86_64__)
// Four patches at a time share each load of the head (8 rows per ymm register, the lanes / 8 slabs in turn); two
// accumulators per patch (even / odd i) hide the FMA latency.
__attribute__((target("avx2,fma"))) void patches_avx2(const EpllFlatTailStage& stage, int k,
                                                      const float* const* patches, const float* squared_norms,
                                                      int count, float* scores) {
  const int d = static_cast<int>(stage.head[0].cols()), lanes = stage.lanes;
  const float* h = stage.heads_by_dim.data() + static_cast<std::size_t>(k) * static_cast<std::size_t>(d) * lanes;
  int e = 0;
  for (; e + 4 <= count; e += 4) {
    const float *c0 = patches[e], *c1 = patches[e + 1], *c2 = patches[e + 2], *c3 = patches[e + 3];
    __m256 q0 = _mm256_setzero_ps(), q1 = q0, q2 = q0, q3 = q0;
    for (int s = 0; s < lanes; s += 8) {
      __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0, b0 = a0, b1 = a0, b2 = a0, b3 = a0;
      int i = 0;
      for (; i + 2 <= d; i += 2) {
        const std::size_t o = static_cast<std::size_t>(i) * lanes + s;
        const __m256 x = _mm256_loadu_ps(h + o), y = _mm256_loadu_ps(h + o + lanes);
        a0 = _mm256_fmadd_ps(_mm256_broadcast_ss(c0 + i), x, a0);
        a1 = _mm256_fmadd_ps(_mm256_broadcast_ss(c1 + i), x, a1);
        a2 = _mm256_fmadd_ps(_mm256_broadcast_ss(c2 + i), x, a2);
        a3 = _mm256_fmadd_ps(_mm256_broadcast_ss(c3 + i), x, a3);
        b0 = _mm256_fmadd_ps(_mm256_broadcast_ss(c0 + i + 1), y, b0);
        b1 = _mm256_fmadd_ps(_mm256_broadcast_ss(c1 + i + 1), y, b1);
        b2 = _mm256_fmadd_ps(_mm256_broadcast_ss(c2 + i + 1), y, b2);
        b3 = _mm256_fmadd_ps(_mm256_broadcast_ss(c3 + i + 1), y, b3);
      }
      if (i < d) {
        const __m256 x = _mm256_loadu_ps(h + static_cast<std::size_t>(i) * lanes + s);
        a0 = _mm256_fmadd_ps(_mm256_broadcast_ss(c0 + i), x, a0);
        a1 = _mm256_fmadd_ps(_mm256_broadcast_ss(c1 + i), x, a1);
        a2 = _mm256_fmadd_ps(_mm256_broadcast_ss(c2 + i), x, a2);
        a3 = _mm256_fmadd_ps(_mm256_broadcast_ss(c3 + i), x, a3);
      }
      a0 = _mm256_add_ps(a0, b0);
      a1 = _mm256_add_ps(a1, b1);
      a2 = _mm256_add_ps(a2, b2);
      a3 = _mm256_add_ps(a3, b3);
      q0 = _mm256_fmadd_ps(a0, a0, q0);
      q1 = _mm256_fmadd_ps(a1, a1, q1);
      q2 = _mm256_fmadd_ps(a2, a2, q2);
      q3 = _mm256_fmadd_ps(a3, a3, q3);
    }
    // Lane sums of q0..q3 in one register: hadd pairs, then the two 128-bit halves.
    const __m256 t = _mm256_hadd_ps(_mm256_hadd_ps(q0, q1), _mm256_hadd_ps(q2, q3));
    alignas(16) float q[4];
    _mm_store_ps(q, _mm_add_ps(_mm256_castps256_ps128(t), _mm256_extractf128_ps(t, 1)));
    for (int j = 0; j < 4; ++j) scores[e + j] = flat_tail_score(stage, k, q[j], squared_norms[e + j]);
  }
  for (; e < count; ++e) {
    const float* c = patches[e];
    __m256 qv = _mm256_setzero_ps();
    for (int s = 0; s < lanes; s += 8) {
      __m256 a = _mm256_setzero_ps(), b = a;
      int i = 0;
      for (; i + 2 <= d; i += 2) {
        const std::size_t o = static_cast<std::size_t>(i) * lanes + s;
        a = _mm256_fmadd_ps(_mm256_broadcast_ss(c + i), _mm256_loadu_ps(h + o), a);
        b = _mm256_fmadd_ps(_mm256_broadcast_ss(c + i + 1), _mm256_loadu_ps(h + o + lanes), b);
      }
      if (i < d)
        a = _mm256_fmadd_ps(_mm256_broadcast_ss(c + i), _mm256_loadu_ps(h + static_cast<std::size_t>(i) * lanes + s),
                            a);
      a = _mm256_add_ps(a, b);
      qv = _mm256_fmadd_ps(a, a, qv);
    }
    const __m128 h4 = _mm_add_ps(_mm256_castps256_ps128(qv), _mm256_extractf128_ps(qv, 1));
    const __m128 h2 = _mm_add_ps(h4, _mm_movehl_ps(h4, h4));
    const float q = _mm_cvtss_f32(_mm_add_ss(h2, _mm_shuffle_ps(h2, h2, 1)));
    scores[e] = flat_tail_score(stage, k, q, squared_norms[e]);
  }
}
#endif

}  // namespace

EpllFlatTailStage prepare_epll_flat_tail_stage(const GaussianMixture& gmm, double beta, int rank) {
  if (!(beta > 0) || !std::isfinite(beta)) throw Error("EPLL flat tail: beta must be positive and finite");
  const int k_count = gmm.size(), d = gmm.dim();
  if (rank < 1 || rank > d)
    throw Error("EPLL flat tail: rank " + std::to_string(rank) + " is not in 1.." + std::to_string(d));
  EpllFlatTailStage stage;
  stage.beta = beta;
  stage.rank = rank;
  stage.head.resize(static_cast<std::size_t>(k_count));
  stage.tail_weight.resize(k_count);
  stage.head_sign.resize(k_count);
  stage.log_norm.resize(k_count);
  const double s = 1.0 / beta, inv_sqrt_d = 1.0 / std::sqrt(double(d));
  tbb::parallel_for(0, k_count, [&](int k) {
    const Eigen::VectorXd& lam = gmm.eigenvalues[static_cast<std::size_t>(k)];  // ascending
    const Eigen::MatrixXd& u = gmm.eigenvectors[static_cast<std::size_t>(k)];
    // The DC direction (smallest eigenvector ∝ 1) is no part of the tail.
    const bool dc_null = d > 1 && std::fabs(u.col(0).sum() * inv_sqrt_d) > 0.999;
    const int first = dc_null ? 1 : 0;        // first tail direction
    const int r = std::min(rank, d - first);  // head directions: d − r .. d − 1
    const int tail = d - first - r;           // tail directions: first .. d − r − 1
    double log_det = dc_null ? std::log(lam(0) + s) : 0.0;
    double w = 0;
    if (tail > 0) {
      const double mean = lam.segment(first, tail).mean();
      w = 1.0 / (mean + s);
      log_det += tail * std::log(mean + s);
    }
    Eigen::MatrixXd head(r, d);
    for (int j = 0; j < r; ++j) {
      const int e = d - r + j;
      log_det += std::log(lam(e) + s);
      // a_j ≤ w with a tail (λ_j ≥ λ̄); without one w = 0 and the head carries a_j itself.
      const double a = 1.0 / (lam(e) + s);
      head.row(j) = std::sqrt(tail > 0 ? std::max(0.0, w - a) : a) * u.col(e).transpose();
    }
    stage.head[static_cast<std::size_t>(k)] = head.cast<float>();
    stage.head_sign(k) = tail > 0 ? -1.0f : 1.0f;
    stage.tail_weight(k) = static_cast<float>(w);
    stage.log_norm(k) = static_cast<float>(std::log(std::max(gmm.weights(k), 1e-300)) - 0.5 * log_det);
  });
  stage.lanes = (rank + 7) / 8 * 8;
  const std::size_t block = static_cast<std::size_t>(d) * static_cast<std::size_t>(stage.lanes);
  stage.heads_by_dim.assign(block * static_cast<std::size_t>(k_count), 0.0f);
  for (int k = 0; k < k_count; ++k) {
    const Eigen::MatrixXf& head = stage.head[static_cast<std::size_t>(k)];
    float* out = stage.heads_by_dim.data() + block * static_cast<std::size_t>(k);
    for (int i = 0; i < d; ++i)
      for (Eigen::Index j = 0; j < head.rows(); ++j) out[static_cast<std::size_t>(i) * stage.lanes + j] = head(j, i);
  }
  return stage;
}

void score_epll_component_flat_tail(const EpllFlatTailStage& stage, int k,
                                    const Eigen::Ref<const Eigen::MatrixXf>& patches,
                                    const Eigen::Ref<const Eigen::RowVectorXf>& squared_norms,
                                    Eigen::Ref<Eigen::RowVectorXf> scores, Eigen::MatrixXf& work) {
  const auto kk = static_cast<std::size_t>(k);
  work.resize(stage.head[kk].rows(), patches.cols());
  work.noalias() = stage.head[kk] * patches;
  scores = stage.log_norm(k) - 0.5f * (stage.head_sign(k) * work.colwise().squaredNorm().array() +
                                       stage.tail_weight(k) * squared_norms.array());
}

void score_epll_component_flat_tail(const EpllFlatTailStage& stage, int k, const float* const* patches,
                                    const float* squared_norms, int count, float* scores, SimdKernel kernel) {
  const bool avx2 = use_avx2_kernel(kernel);
  if (count <= 0) return;
#if defined(__x86_64__)
  if (avx2) {
    patches_avx2(stage, k, patches, squared_norms, count, scores);
    return;
  }
#endif
  patches_portable(stage, k, patches, squared_norms, count, scores);
}

}  // namespace mrf3d

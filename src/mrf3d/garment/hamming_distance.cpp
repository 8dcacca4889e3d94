#include "mrf3d/garment/hamming_distance.h"

#include <algorithm>
#include <array>
#include <bit>
#include <climits>
#include <cstdlib>
#include <limits>
#include <string>
#include <type_traits>

#include "mrf3d/util/error.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace mrf3d {

namespace {

using Kernel = void (*)(const std::uint64_t*, const std::uint64_t*, int, int, int, int*);

void shifts_portable(const std::uint64_t* a, const std::uint64_t* b2, int words, int wps, int sectors, int* out) {
  for (int s = 0; s < sectors; ++s) {
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;  // b[w + s·wps mod W]
    int d = 0;
    for (int w = 0; w < words; ++w) d += std::popcount(a[w] ^ b[w]);
    out[s] = d;
  }
}

#if defined(__x86_64__)
using WordsKernel = int (*)(const std::uint64_t*, const std::uint64_t*, int);

int words_portable(const std::uint64_t* a, const std::uint64_t* b, int words) {
  int d = 0;
  for (int w = 0; w < words; ++w) d += std::popcount(a[w] ^ b[w]);
  return d;
}

__attribute__((target("popcnt"))) int words_popcnt(const std::uint64_t* a, const std::uint64_t* b, int words) {
  long long d0 = 0, d1 = 0, d2 = 0, d3 = 0;
  int w = 0;
  for (; w + 4 <= words; w += 4) {
    d0 += __builtin_popcountll(a[w] ^ b[w]);
    d1 += __builtin_popcountll(a[w + 1] ^ b[w + 1]);
    d2 += __builtin_popcountll(a[w + 2] ^ b[w + 2]);
    d3 += __builtin_popcountll(a[w + 3] ^ b[w + 3]);
  }
  for (; w < words; ++w) d0 += __builtin_popcountll(a[w] ^ b[w]);
  return static_cast<int>(d0 + d1 + d2 + d3);
}

__attribute__((target("popcnt"))) void shifts_popcnt(const std::uint64_t* a, const std::uint64_t* b2, int words,
                                                     int wps, int sectors, int* out) {
  for (int s = 0; s < sectors; ++s) out[s] = words_popcnt(a, b2 + static_cast<std::ptrdiff_t>(s) * wps, words);
}

// The 16 × 16 × 16 layout (64 words, 4 per sector): the 16 shifts' counts stay in 16 registers while each of a's
// 8 vectors is loaded once, and one transposing tree (46 instructions) sums the 16 × 8 lanes, where the generic
// loop below spilled every shift's lanes to memory and added them one by one.
// The totals of 16 accumulators of 8 qword partial sums each (acc[s]: shift s) in shift order, as two halves of 8
// dwords (shifts 0–7, 8–15): one transposing tree of 46 instructions instead of 16 horizontal sums.
// (The maskz forms with every lane set: GCC 12 warns on the plain forms' undefined pass-through operand.)
__attribute__((target("avx512f,avx512vpopcntdq"), always_inline)) inline void lane_totals16_avx512(const __m512i* acc,
                                                                                                   __m256i* half) {
  // Level 1: v[k] 128-bit lane i = (shift 2k, shift 2k + 1) partials.
  __m512i v[8];
#pragma GCC unroll 8
  for (int k = 0; k < 8; ++k)
    v[k] = _mm512_add_epi64(_mm512_maskz_unpacklo_epi64(0xff, acc[2 * k], acc[2 * k + 1]),
                            _mm512_maskz_unpackhi_epi64(0xff, acc[2 * k], acc[2 * k + 1]));
  // Level 2: u[m] lanes = (4m, 4m+1) halves twice, then (4m+2, 4m+3) halves twice.
  __m512i u[4];
#pragma GCC unroll 4
  for (int m = 0; m < 4; ++m)
    u[m] = _mm512_add_epi64(_mm512_maskz_shuffle_i64x2(0xff, v[2 * m], v[2 * m + 1], _MM_SHUFFLE(2, 0, 2, 0)),
                            _mm512_maskz_shuffle_i64x2(0xff, v[2 * m], v[2 * m + 1], _MM_SHUFFLE(3, 1, 3, 1)));
    // Level 3: the totals of shifts 8n … 8n + 7 in lane order, narrowed to dwords.
#pragma GCC unroll 2
  for (int n = 0; n < 2; ++n) {
    const __m512i z =
        _mm512_add_epi64(_mm512_maskz_shuffle_i64x2(0xff, u[2 * n], u[2 * n + 1], _MM_SHUFFLE(2, 0, 2, 0)),
                         _mm512_maskz_shuffle_i64x2(0xff, u[2 * n], u[2 * n + 1], _MM_SHUFFLE(3, 1, 3, 1)));
    half[n] = _mm512_maskz_cvtepi64_epi32(0xff, z);
  }
}

__attribute__((target("avx512f,avx512vpopcntdq"))) void shifts16_avx512(const std::uint64_t* a, const std::uint64_t* b2,
                                                                        int* out) {
  __m512i acc[16];
#pragma GCC unroll 16
  for (int s = 0; s < 16; ++s) acc[s] = _mm512_setzero_si512();
#pragma GCC unroll 8
  for (int c = 0; c < 8; ++c) {
    const __m512i x = _mm512_loadu_si512(a + 8 * c);
#pragma GCC unroll 16
    for (int s = 0; s < 16; ++s)
      acc[s] =
          _mm512_add_epi64(acc[s], _mm512_popcnt_epi64(_mm512_xor_si512(x, _mm512_loadu_si512(b2 + 4 * s + 8 * c))));
  }
  // acc[s] holds 8 partial sums of shift s; the halves are stored as they are (one 16-dword vector and a 512-bit
  // store measured 6 % slower in the full scan).
  __m256i half[2];
  lane_totals16_avx512(acc, half);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out), half[0]);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + 8), half[1]);
}

__attribute__((target("avx512f,avx512vpopcntdq"))) void shifts_avx512(const std::uint64_t* a, const std::uint64_t* b2,
                                                                      int words, int wps, int sectors, int* out) {
  if (words == 64 && wps == 4 && sectors == 16) {
    shifts16_avx512(a, b2, out);
    return;
  }
  if (words % 8 != 0) {
    shifts_popcnt(a, b2, words, wps, sectors, out);
    return;
  }
  for (int s = 0; s < sectors; ++s) {
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;
    __m512i acc0 = _mm512_setzero_si512(), acc1 = _mm512_setzero_si512();
    int w = 0;
    for (; w + 16 <= words; w += 16) {
      const __m512i x0 = _mm512_xor_si512(_mm512_loadu_si512(a + w), _mm512_loadu_si512(b + w));
      const __m512i x1 = _mm512_xor_si512(_mm512_loadu_si512(a + w + 8), _mm512_loadu_si512(b + w + 8));
      acc0 = _mm512_add_epi64(acc0, _mm512_popcnt_epi64(x0));
      acc1 = _mm512_add_epi64(acc1, _mm512_popcnt_epi64(x1));
    }
    for (; w < words; w += 8)
      acc0 = _mm512_add_epi64(
          acc0, _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(a + w), _mm512_loadu_si512(b + w))));
    // (_mm512_reduce_add_epi64 trips a GCC 12 -Wmaybe-uninitialized false positive.)
    alignas(64) std::int64_t lanes[8];
    _mm512_store_si512(lanes, _mm512_add_epi64(acc0, acc1));
    out[s] = static_cast<int>(lanes[0] + lanes[1] + lanes[2] + lanes[3] + lanes[4] + lanes[5] + lanes[6] + lanes[7]);
  }
}

// staged_min_shift_distance for the 16 × 16 × 16 layout (a and b group-major), the group bounds computed here from
// the profiles (one call per candidate instead of two): per word group the 16 shifts' counts
// in 16 registers (2 vectors of a, 2 unaligned loads of b per shift), one lane tree, then the early-out test.
__attribute__((target("avx512f,avx512bw,avx512vpopcntdq"))) int staged_avx512(const std::uint64_t* a_gm,
                                                                              const std::uint64_t* b_gm2,
                                                                              const std::uint8_t* pa,
                                                                              const std::uint8_t* pb, const int* order,
                                                                              int lim, int* arg, int* d) {
  // The word groups' profile bounds (group_profile_bounds): one VPSADBW per group of 64 cell columns.
  alignas(64) std::uint64_t sad[4][8];
#pragma GCC unroll 4
  for (int g = 0; g < 4; ++g)
    _mm512_store_si512(sad[g], _mm512_sad_epu8(_mm512_loadu_si512(pa + 64 * g), _mm512_loadu_si512(pb + 64 * g)));
  int pg[4];
#pragma GCC unroll 4
  for (int g = 0; g < 4; ++g)
    pg[g] =
        static_cast<int>(sad[g][0] + sad[g][1] + sad[g][2] + sad[g][3] + sad[g][4] + sad[g][5] + sad[g][6] + sad[g][7]);
  __m512i total = _mm512_setzero_si512();
  int rest = pg[0] + pg[1] + pg[2] + pg[3];
  const __m512i limit = _mm512_set1_epi32(lim);
  for (int k = 0; k < 4; ++k) {
    const int g = order[k];
    rest -= pg[g];
    const __m512i a0 = _mm512_loadu_si512(a_gm + 16 * g), a1 = _mm512_loadu_si512(a_gm + 16 * g + 8);
    const std::uint64_t* b = b_gm2 + 32 * g;
    __m512i acc[16];
#pragma GCC unroll 16
    for (int s = 0; s < 16; ++s)
      acc[s] = _mm512_add_epi64(_mm512_popcnt_epi64(_mm512_xor_si512(a0, _mm512_loadu_si512(b + s))),
                                _mm512_popcnt_epi64(_mm512_xor_si512(a1, _mm512_loadu_si512(b + s + 8))));
    __m256i half[2];
    lane_totals16_avx512(acc, half);
    total = _mm512_add_epi32(total, _mm512_maskz_inserti64x4(0xff, _mm512_castsi256_si512(half[0]), half[1], 1));
    if (k < 3 && _mm512_cmple_epi32_mask(_mm512_add_epi32(total, _mm512_set1_epi32(rest)), limit) == 0) {
      *arg = -1;
      return -1;
    }
  }
  _mm512_storeu_si512(d, total);
  *arg = static_cast<int>(std::min_element(d, d + 16) - d);  // (_mm512_reduce_min_epi32 trips GCC 12's warning)
  return d[*arg];
}
#endif

using ProfileKernel = int (*)(const std::uint8_t*, const std::uint8_t*, int);

int profile_l1_portable(const std::uint8_t* pa, const std::uint8_t* pb, int n) {
  int sum = 0;  // GCC turns this loop into PSADBW at -O2 and above
  for (int j = 0; j < n; ++j) sum += std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}

using WeightedProfileKernel = int (*)(const std::uint8_t*, const std::uint8_t*, const std::uint8_t*, int);

int weighted_profile_portable(const std::uint8_t* pa, const std::uint8_t* pb, const std::uint8_t* wq, int n) {
  int sum = 0;
  for (int j = 0; j < n; ++j) sum += wq[j] * std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}

#if defined(__x86_64__)
// |a − b| per byte (unsigned) times 7-bit weights: VPMADDUBSW sums byte pairs into int16 (saturating, which can
// only lower the bound), VPMADDWD sums int16 pairs into int32.
__attribute__((target("avx512f,avx512bw"))) int weighted_profile_avx512(const std::uint8_t* pa, const std::uint8_t* pb,
                                                                        const std::uint8_t* wq, int n) {
  __m512i acc = _mm512_setzero_si512();
  const __m512i ones = _mm512_set1_epi16(1);
  int j = 0;
  for (; j + 64 <= n; j += 64) {
    const __m512i a = _mm512_loadu_si512(pa + j), b = _mm512_loadu_si512(pb + j);
    const __m512i d = _mm512_sub_epi8(_mm512_max_epu8(a, b), _mm512_min_epu8(a, b));
    const __m512i p16 = _mm512_maddubs_epi16(d, _mm512_loadu_si512(wq + j));
    acc = _mm512_add_epi32(acc, _mm512_madd_epi16(p16, ones));
  }
  alignas(64) std::int32_t lanes[16];
  _mm512_store_si512(lanes, acc);
  int sum = 0;
  for (const std::int32_t v : lanes) sum += v;
  for (; j < n; ++j) sum += wq[j] * std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}

__attribute__((target("avx2"))) int weighted_profile_avx2(const std::uint8_t* pa, const std::uint8_t* pb,
                                                          const std::uint8_t* wq, int n) {
  __m256i acc = _mm256_setzero_si256();
  const __m256i ones = _mm256_set1_epi16(1);
  int j = 0;
  for (; j + 32 <= n; j += 32) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pa + j));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pb + j));
    const __m256i d = _mm256_sub_epi8(_mm256_max_epu8(a, b), _mm256_min_epu8(a, b));
    const __m256i p16 = _mm256_maddubs_epi16(d, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(wq + j)));
    acc = _mm256_add_epi32(acc, _mm256_madd_epi16(p16, ones));
  }
  alignas(32) std::int32_t lanes[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), acc);
  int sum = 0;
  for (const std::int32_t v : lanes) sum += v;
  for (; j < n; ++j) sum += wq[j] * std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}

__attribute__((target("avx2"))) inline int lane_sum_avx2(__m256i acc) {
  const __m128i h = _mm_add_epi64(_mm256_castsi256_si128(acc), _mm256_extracti128_si256(acc, 1));
  return static_cast<int>(_mm_cvtsi128_si64(_mm_add_epi64(h, _mm_unpackhi_epi64(h, h))));
}

__attribute__((target("avx2"))) int profile_l1_avx2(const std::uint8_t* pa, const std::uint8_t* pb, int n) {
  __m256i acc = _mm256_setzero_si256();
  int j = 0;
  for (; j + 32 <= n; j += 32)
    acc = _mm256_add_epi64(acc, _mm256_sad_epu8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(pa + j)),
                                                _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pb + j))));
  int sum = lane_sum_avx2(acc);  // (a store and four loads stalled on store forwarding)
  for (; j < n; ++j) sum += std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}

__attribute__((target("avx512f,avx512bw"))) int profile_l1_avx512(const std::uint8_t* pa, const std::uint8_t* pb,
                                                                  int n) {
  __m512i acc = _mm512_setzero_si512();
  int j = 0;
  for (; j + 64 <= n; j += 64)
    acc = _mm512_add_epi64(acc, _mm512_sad_epu8(_mm512_loadu_si512(pa + j), _mm512_loadu_si512(pb + j)));
  alignas(64) std::int64_t lanes[8];
  _mm512_store_si512(lanes, acc);
  int sum = static_cast<int>(lanes[0] + lanes[1] + lanes[2] + lanes[3] + lanes[4] + lanes[5] + lanes[6] + lanes[7]);
  for (; j < n; ++j) sum += std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
  return sum;
}
#endif

#if defined(__x86_64__)
// Every shift by nibble lookup (VPSHUFB) on 256-bit XORs, byte counts summed by VPSADBW; measured against the
// scalar POPCNT kernel on this AVX2 host in bench_garment (full scan rows).
__attribute__((target("avx2,popcnt"))) void shifts_avx2(const std::uint64_t* a, const std::uint64_t* b2, int words,
                                                        int wps, int sectors, int* out) {
  if (words % 4 != 0) {
    shifts_popcnt(a, b2, words, wps, sectors, out);
    return;
  }
  const __m256i table =
      _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4);
  const __m256i low = _mm256_set1_epi8(0x0f), zero = _mm256_setzero_si256();
#define MRF3D_NIBBLE_COUNT(x)                                             \
  _mm256_add_epi8(_mm256_shuffle_epi8(table, _mm256_and_si256((x), low)), \
                  _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16((x), 4), low)))
  // Four shifts per pass share the loads of a; byte counters take ≤ 8 per vector, so flush every 31 vectors.
  int s = 0;
  for (; s + 4 <= sectors; s += 4) {
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;
    const std::ptrdiff_t o = wps;
    __m256i t0 = zero, t1 = zero, t2 = zero, t3 = zero, c0 = zero, c1 = zero, c2 = zero, c3 = zero;
    int pending = 0;
    for (int w = 0; w < words; w += 4) {
      const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + w));
      c0 = _mm256_add_epi8(
          c0, MRF3D_NIBBLE_COUNT(_mm256_xor_si256(x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + w)))));
      c1 = _mm256_add_epi8(
          c1, MRF3D_NIBBLE_COUNT(_mm256_xor_si256(x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + o + w)))));
      c2 = _mm256_add_epi8(c2, MRF3D_NIBBLE_COUNT(_mm256_xor_si256(
                                   x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 2 * o + w)))));
      c3 = _mm256_add_epi8(c3, MRF3D_NIBBLE_COUNT(_mm256_xor_si256(
                                   x, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 3 * o + w)))));
      if (++pending == 31 || w + 4 >= words) {
        t0 = _mm256_add_epi64(t0, _mm256_sad_epu8(c0, zero));
        t1 = _mm256_add_epi64(t1, _mm256_sad_epu8(c1, zero));
        t2 = _mm256_add_epi64(t2, _mm256_sad_epu8(c2, zero));
        t3 = _mm256_add_epi64(t3, _mm256_sad_epu8(c3, zero));
        c0 = c1 = c2 = c3 = zero;
        pending = 0;
      }
    }
    out[s] = lane_sum_avx2(t0);
    out[s + 1] = lane_sum_avx2(t1);
    out[s + 2] = lane_sum_avx2(t2);
    out[s + 3] = lane_sum_avx2(t3);
  }
  for (; s < sectors; ++s) {
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;
    __m256i t = zero, c = zero;
    int pending = 0;
    for (int w = 0; w < words; w += 4) {
      c = _mm256_add_epi8(
          c, MRF3D_NIBBLE_COUNT(_mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + w)),
                                                 _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + w)))));
      if (++pending == 31 || w + 4 >= words) {
        t = _mm256_add_epi64(t, _mm256_sad_epu8(c, zero));
        c = zero;
        pending = 0;
      }
    }
    out[s] = lane_sum_avx2(t);
  }
#undef MRF3D_NIBBLE_COUNT
}
#endif

using GroupProfileKernel = int (*)(const std::uint8_t*, const std::uint8_t*, int, int, int*);
using MixedBoundKernel = void (*)(const std::uint8_t*, const int*, const std::uint8_t*, int, int, int*, int*);
using ManyProfilesKernel = void (*)(const std::uint8_t*, std::size_t, const std::uint8_t*, int, int, float*,
                                    std::size_t);
using ManyWeightedProfilesKernel = void (*)(const std::uint8_t*, std::size_t, const std::uint8_t*, int,
                                            const std::uint8_t*, int, float, float*, std::size_t);

// out[q·stride + c] = scale · pair(profile of code c, profile of query q): the bounds of a run of codes one pair at a
// time (the portable kernels).
template <class Pair>
void bounds_pair_by_pair(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, int n, float scale,
                         float* out, std::size_t stride, Pair pair) {
  for (std::size_t c = 0; c < ncodes; ++c)
    for (int q = 0; q < nq; ++q)
      out[static_cast<std::size_t>(q) * stride + c] =
          scale *
          static_cast<float>(pair(pa + c * static_cast<std::size_t>(n), pq + static_cast<std::ptrdiff_t>(q) * n));
}

void many_weighted_profiles_portable(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq,
                                     const std::uint8_t* wq, int n, float scale, float* out, std::size_t stride) {
  bounds_pair_by_pair(pa, ncodes, pq, nq, n, scale, out, stride, [&](const std::uint8_t* a, const std::uint8_t* b) {
    return weighted_profile_portable(a, b, wq, n);
  });
}
using GroupCountsKernel = void (*)(const std::uint64_t*, int, int, std::uint8_t*);

void group_counts_portable(const std::uint64_t* code, int sectors, int wps, std::uint8_t* out) {
  for (int sector = 0; sector < sectors; ++sector)
    for (int g = 0; g < wps; ++g)
      out[g * sectors + sector] = static_cast<std::uint8_t>(std::popcount(code[sector * wps + g]));
}

#if defined(__x86_64__)
__attribute__((target("popcnt"))) void group_counts_popcnt(const std::uint64_t* code, int sectors, int wps,
                                                           std::uint8_t* out) {
  for (int sector = 0; sector < sectors; ++sector)
    for (int g = 0; g < wps; ++g)
      out[g * sectors + sector] = static_cast<std::uint8_t>(__builtin_popcountll(code[sector * wps + g]));
}
#endif

using LadderKernel = int (*)(const std::uint64_t*, const std::uint64_t*, int, int, const int*, const int*, int, int,
                             int*, std::int64_t*);

// The shift ladder (header); inlined into each target below so that the popcounts become POPCNT where it exists.
// S, WPS: the layout's Φ and words per sector when known at compile time (0: take sectors, wps).
// ShiftDistance (optional): a callable (a, b) → a whole shift's exact distance, used in place of the word-group
// steps (with AVX-512 a whole 64-word shift costs about what one scalar group did).
struct NoShiftDistance {};

template <int S, int WPS, class ShiftDistance = NoShiftDistance>
__attribute__((always_inline)) inline int ladder_body(const std::uint64_t* a, const std::uint64_t* b2, int sectors,
                                                      int wps, const int* lb, const int* lbg, int lim, int max_singles,
                                                      int* shift, std::int64_t* computed,
                                                      ShiftDistance shift_distance = {}) {
  if constexpr (S > 0) sectors = S;
  if constexpr (WPS > 0) wps = WPS;
  int s0 = 0;
  for (int s = 1; s < sectors; ++s) s0 = lb[s] < lb[s0] ? s : s0;
  int best = std::numeric_limits<int>::max(), arg = -1;
  std::int64_t started = 0;
  // (Both lambdas must be inlined: outside the POPCNT target a popcount is a libgcc call.)
  auto consider = [&](int s) __attribute__((always_inline)) {
    const int cap = std::min(lim, s < arg ? best : best - 1);
    if (lb[s] > cap) return;
    ++started;
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;
    const int* bg = lbg + static_cast<std::ptrdiff_t>(s) * wps;
    auto group = [&](int g) __attribute__((always_inline)) {
      long long d0 = 0, d1 = 0;
      int k = 0;
      for (; k + 2 <= sectors; k += 2) {
        d0 += __builtin_popcountll(a[k * wps + g] ^ b[k * wps + g]);
        d1 += __builtin_popcountll(a[(k + 1) * wps + g] ^ b[(k + 1) * wps + g]);
      }
      if (k < sectors) d0 += __builtin_popcountll(a[k * wps + g] ^ b[k * wps + g]);
      return static_cast<int>(d0 + d1);
    };
    int h = 0;
    if constexpr (!std::is_same_v<ShiftDistance, NoShiftDistance>) {
      h = shift_distance(a, b);
      if (h > cap) return;
    } else if constexpr (WPS == 4) {
      // The two groups with the largest bounds first (their mismatches are the likeliest to pass the cap: on real
      // shorts codes 1.45 instead of 2.1 groups a shift), then the other two at once.
      int g0 = 0;
      for (int g = 1; g < 4; ++g) g0 = bg[g] > bg[g0] ? g : g0;
      h = group(g0);
      int rest = lb[s] - bg[g0];
      if (h + rest > cap) return;
      int g1 = g0 == 0 ? 1 : 0;
      for (int g = 0; g < 4; ++g) g1 = g != g0 && bg[g] > bg[g1] ? g : g1;
      h += group(g1);
      rest -= bg[g1];
      if (h + rest > cap) return;
      for (int g = 0; g < 4; ++g) h += g == g0 || g == g1 ? 0 : group(g);
      if (h > cap) return;
    } else {
      int rest = lb[s];
      for (int g = 0; g < wps; ++g) {
        h += group(g);
        rest -= bg[g];
        if (h + rest > cap) return;
      }
    }
    best = h;  // ≤ cap: below the minimum so far, or equal to it at a smaller shift
    arg = s;
  };
  if (lb[s0] <= lim) {
    consider(s0);
    if constexpr (S == 16) {
      // The shifts whose bound admits the code at all, as a bit mask (few on garment codes): no branch per shift.
      const int cap = std::min(lim, best);
      unsigned mask = 0;
      for (int s = 0; s < 16; ++s) mask |= static_cast<unsigned>(lb[s] <= cap) << s;
      mask &= ~(1u << s0);
      if (__builtin_popcount(mask) > max_singles) {  // the bounds reject too few shifts: the caller's Φ-shift kernel
        *computed += started;
        *shift = -2;
        return 0;
      }
      while (mask) {
        consider(std::countr_zero(mask));
        mask &= mask - 1;
      }
    } else {
      int left = 0;
      for (int s = 0; s < sectors; ++s) left += s != s0 && lb[s] <= std::min(lim, best);
      if (left > max_singles) {
        *computed += started;
        *shift = -2;
        return 0;
      }
      for (int s = 0; s < sectors; ++s)
        if (s != s0) consider(s);
    }
  }
  *computed += started;
  *shift = arg;
  return arg < 0 ? (lim == std::numeric_limits<int>::max() ? lim : lim + 1) : best;
}

int ladder_portable(const std::uint64_t* a, const std::uint64_t* b2, int sectors, int wps, const int* lb,
                    const int* lbg, int lim, int max_singles, int* shift, std::int64_t* computed) {
  if (sectors == 16 && wps == 4)
    return ladder_body<16, 4>(a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed);
  return ladder_body<0, 0>(a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed);
}

#if defined(__x86_64__)
__attribute__((target("popcnt"))) int ladder_popcnt(const std::uint64_t* a, const std::uint64_t* b2, int sectors,
                                                    int wps, const int* lb, const int* lbg, int lim, int max_singles,
                                                    int* shift, std::int64_t* computed) {
  if (sectors == 16 && wps == 4)
    return ladder_body<16, 4>(a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed);
  return ladder_body<0, 0>(a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed);
}
// One shift's distance of the 16 × 16 × 16 layout (64 words): 8 vector XORs and VPOPCNTQs.
__attribute__((target("avx512f,avx512vpopcntdq,avx2"))) inline int shift_distance64_avx512(const std::uint64_t* a,
                                                                                           const std::uint64_t* b) {
  __m512i acc0 = _mm512_setzero_si512(), acc1 = _mm512_setzero_si512();
#pragma GCC unroll 4
  for (int c = 0; c < 64; c += 16) {
    acc0 = _mm512_add_epi64(
        acc0, _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(a + c), _mm512_loadu_si512(b + c))));
    acc1 = _mm512_add_epi64(
        acc1, _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(a + c + 8), _mm512_loadu_si512(b + c + 8))));
  }
  const __m512i acc = _mm512_add_epi64(acc0, acc1);
  const __m256i h =
      _mm256_add_epi64(_mm512_maskz_extracti64x4_epi64(0xf, acc, 0), _mm512_maskz_extracti64x4_epi64(0xf, acc, 1));
  const __m128i q = _mm_add_epi64(_mm256_castsi256_si128(h), _mm256_extracti128_si256(h, 1));
  return static_cast<int>(_mm_cvtsi128_si64(_mm_add_epi64(q, _mm_unpackhi_epi64(q, q))));
}

__attribute__((target("avx512f,avx512vpopcntdq,avx2,popcnt"))) int ladder_avx512(const std::uint64_t* a,
                                                                                 const std::uint64_t* b2, int sectors,
                                                                                 int wps, const int* lb, const int* lbg,
                                                                                 int lim, int max_singles, int* shift,
                                                                                 std::int64_t* computed) {
  if (sectors == 16 && wps == 4)
    return ladder_body<16, 4>(
        a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed,
        [](const std::uint64_t* x, const std::uint64_t* y)
            __attribute__((always_inline)) { return shift_distance64_avx512(x, y); });
  return ladder_body<0, 0>(a, b2, sectors, wps, lb, lbg, lim, max_singles, shift, computed);
}
#endif

int group_profile_portable(const std::uint8_t* pa, const std::uint8_t* pb, int n, int wps, int* pg) {
  int total = 0;
  for (int g = 0; g < wps; ++g) {
    const int end = std::min(n, 64 * g + 64);
    int sum = 0;
    for (int j = 64 * g; j < end; ++j) sum += std::abs(static_cast<int>(pa[j]) - static_cast<int>(pb[j]));
    pg[g] = sum;
    total += sum;
  }
  return total;
}

void mixed_bounds_portable(const std::uint8_t* ca, const int* pg, const std::uint8_t* cqs, int sectors, int wps,
                           int* out, int* out_groups) {
  const std::ptrdiff_t words = static_cast<std::ptrdiff_t>(sectors) * wps;
  for (int s = 0; s < sectors; ++s) {
    const std::uint8_t* q = cqs + s * words;
    int total = 0;
    for (int g = 0; g < wps; ++g) {
      const std::ptrdiff_t o = static_cast<std::ptrdiff_t>(g) * sectors;
      int sum = 0;
      for (int k = 0; k < sectors; ++k) sum += std::abs(static_cast<int>(ca[o + k]) - static_cast<int>(q[o + k]));
      total += std::max(pg[g], sum);
      out_groups[s * wps + g] = std::max(pg[g], sum);
    }
    out[s] = total;
  }
}

void many_profiles_portable(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, int n,
                            float* out, std::size_t stride) {
  bounds_pair_by_pair(pa, ncodes, pq, nq, n, 1.0f, out, stride,
                      [n](const std::uint8_t* a, const std::uint8_t* b) { return profile_l1_portable(a, b, n); });
}

#if defined(__x86_64__)
// 16 × 16 × 16 codes: four word groups of 64 profile entries.
__attribute__((target("avx2"))) int group_profile_avx2(const std::uint8_t* pa, const std::uint8_t* pb, int n, int wps,
                                                       int* pg) {
  if (n != 256 || wps != 4) return group_profile_portable(pa, pb, n, wps, pg);
  int total = 0;
  for (int g = 0; g < 4; ++g) {
    const __m256i* a = reinterpret_cast<const __m256i*>(pa + 64 * g);
    const __m256i* b = reinterpret_cast<const __m256i*>(pb + 64 * g);
    pg[g] = lane_sum_avx2(_mm256_add_epi64(_mm256_sad_epu8(_mm256_loadu_si256(a), _mm256_loadu_si256(b)),
                                           _mm256_sad_epu8(_mm256_loadu_si256(a + 1), _mm256_loadu_si256(b + 1))));
    total += pg[g];
  }
  return total;
}

// One shift's half-group sums of the mixed bound (below), in lanes [g0 lo, g0 hi, g2 lo, g2 hi | g1 lo, g1 hi, g3 lo,
// g3 hi].
__attribute__((target("avx2"))) inline __m256i mixed_pair_avx2(__m256i a0, __m256i a1, const std::uint8_t* cq) {
  const __m256i* q = reinterpret_cast<const __m256i*>(cq);
  const __m256i x = _mm256_sad_epu8(a0, _mm256_loadu_si256(q));
  const __m256i y = _mm256_sad_epu8(a1, _mm256_loadu_si256(q + 1));
  return _mm256_shuffle_epi32(_mm256_or_si256(x, _mm256_slli_epi64(y, 32)), 0xD8);
}

// 16 sectors × 4 word groups: a's 64 group-major counts stay in two registers; VPSADBW sums each half group (8
// sectors), the halves are paired in 32-bit lanes, and the max with the groups' profile bounds taken per lane.
__attribute__((target("avx2"))) void mixed_bounds_avx2(const std::uint8_t* ca, const int* pg, const std::uint8_t* cqs,
                                                       int sectors, int wps, int* out, int* out_groups) {
  if (sectors != 16 || wps != 4) {
    mixed_bounds_portable(ca, pg, cqs, sectors, wps, out, out_groups);
    return;
  }
  const __m256i a0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ca));
  const __m256i a1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ca + 32));
  // Per shift, VPSADBW gives [g0 lo, g0 hi | g1 lo, g1 hi] and [g2 lo, g2 hi | g3 lo, g3 hi] (halves of 8 sectors);
  // paired into 32-bit lanes [g0 lo, g0 hi, g2 lo, g2 hi | g1 lo, g1 hi, g3 lo, g3 hi], two shifts s, t summed by
  // VPHADDD into [G0s, G2s, G0t, G2t | G1s, G3s, G1t, G3t], and the max with the groups' profile bounds taken per
  // lane. Four shifts a pass.
  const __m256i p = _mm256_setr_epi32(pg[0], pg[2], pg[0], pg[2], pg[1], pg[3], pg[1], pg[3]);
  const __m256i order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);  // → [G0s, G1s, G2s, G3s, G0t, …]
  for (int s = 0; s < 16; s += 4) {
    const std::uint8_t* q = cqs + 64 * s;
    const __m256i m01 =
        _mm256_max_epu32(_mm256_hadd_epi32(mixed_pair_avx2(a0, a1, q), mixed_pair_avx2(a0, a1, q + 64)), p);
    const __m256i m23 =
        _mm256_max_epu32(_mm256_hadd_epi32(mixed_pair_avx2(a0, a1, q + 128), mixed_pair_avx2(a0, a1, q + 192)), p);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out_groups + 4 * s), _mm256_permutevar8x32_epi32(m01, order));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out_groups + 4 * s + 8), _mm256_permutevar8x32_epi32(m23, order));
    const __m256i t = _mm256_hadd_epi32(m01, m23);  // [G0+G2 of s … s+3 | G1+G3 of s … s+3]
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + s),
                     _mm_add_epi32(_mm256_castsi256_si128(t), _mm256_extracti128_si256(t, 1)));
  }
}

// One code's profile against several queries' with 7-bit weights: four queries a pass, each entry block of a and of
// the weights loaded once for the four (a's whole profile and the weights in registers would spill).
__attribute__((target("avx2"))) inline __m256i weighted_term_avx2(__m256i a, __m256i b, __m256i w) {
  const __m256i d = _mm256_sub_epi8(_mm256_max_epu8(a, b), _mm256_min_epu8(a, b));
  return _mm256_madd_epi16(_mm256_maddubs_epi16(d, w), _mm256_set1_epi16(1));
}

__attribute__((target("avx2"))) inline int lane_sum32_avx2(__m256i acc) {
  __m128i h = _mm_add_epi32(_mm256_castsi256_si128(acc), _mm256_extracti128_si256(acc, 1));
  h = _mm_add_epi32(h, _mm_shuffle_epi32(h, 0x4E));
  return _mm_cvtsi128_si32(_mm_add_epi32(h, _mm_shuffle_epi32(h, 0xB1)));
}

// Per code, four queries at a time share its profile's and the weights' loads.
__attribute__((target("avx2"))) void many_weighted_profiles_avx2(const std::uint8_t* pa, std::size_t ncodes,
                                                                 const std::uint8_t* pq, int nq, const std::uint8_t* wq,
                                                                 int n, float scale, float* out, std::size_t stride) {
  for (std::size_t c = 0; c < ncodes; ++c, pa += n) {
    int q = 0;
    if (n == 256)
      for (; q + 4 <= nq; q += 4) {
        const __m256i* b0 = reinterpret_cast<const __m256i*>(pq + static_cast<std::ptrdiff_t>(q) * 256);
        __m256i acc0 = _mm256_setzero_si256(), acc1 = acc0, acc2 = acc0, acc3 = acc0;
        for (int j = 0; j < 8; ++j) {
          const __m256i aj = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pa) + j);
          const __m256i wj = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(wq) + j);
          acc0 = _mm256_add_epi32(acc0, weighted_term_avx2(aj, _mm256_loadu_si256(b0 + j), wj));
          acc1 = _mm256_add_epi32(acc1, weighted_term_avx2(aj, _mm256_loadu_si256(b0 + 8 + j), wj));
          acc2 = _mm256_add_epi32(acc2, weighted_term_avx2(aj, _mm256_loadu_si256(b0 + 16 + j), wj));
          acc3 = _mm256_add_epi32(acc3, weighted_term_avx2(aj, _mm256_loadu_si256(b0 + 24 + j), wj));
        }
        float* o = out + static_cast<std::size_t>(q) * stride + c;
        o[0] = scale * static_cast<float>(lane_sum32_avx2(acc0));
        o[stride] = scale * static_cast<float>(lane_sum32_avx2(acc1));
        o[2 * stride] = scale * static_cast<float>(lane_sum32_avx2(acc2));
        o[3 * stride] = scale * static_cast<float>(lane_sum32_avx2(acc3));
      }
    for (; q < nq; ++q)
      out[static_cast<std::size_t>(q) * stride + c] =
          scale * static_cast<float>(weighted_profile_avx2(pa, pq + static_cast<std::ptrdiff_t>(q) * n, wq, n));
  }
}

// AVX-512 VNNI: |a − b| (unsigned bytes) times the 7-bit weights (signed bytes) summed four bytes at a time into
// int32 lanes by one VPDPBUSD, against VPMADDUBSW + VPMADDWD on half the width in AVX2 (the same sums: the AVX2
// pair sums, ≤ 2 · 16 · 127, never saturate). 256 entries: the weights and one side in 4 registers each.
__attribute__((target("avx512f,avx512bw,avx512vnni,avx2"), always_inline)) inline int weighted256_avx512(
    const __m512i* a, const std::uint8_t* pb, const __m512i* w) {
  __m512i acc = _mm512_setzero_si512();
#pragma GCC unroll 4
  for (int k = 0; k < 4; ++k) {
    const __m512i b = _mm512_loadu_si512(pb + 64 * k);
    acc = _mm512_dpbusd_epi32(acc, _mm512_sub_epi8(_mm512_max_epu8(a[k], b), _mm512_min_epu8(a[k], b)), w[k]);
  }
  // (maskz extracts: GCC 12 warns on the undefined pass-through operand of the plain forms.)
  const __m256i h =
      _mm256_add_epi32(_mm512_maskz_extracti64x4_epi64(0xff, acc, 0), _mm512_maskz_extracti64x4_epi64(0xff, acc, 1));
  return lane_sum32_avx2(h);
}

// A run of codes against nq queries, 256 profile entries each: one side in 4 registers (the query when it is alone,
// the codes streaming past it; else each code in turn, loaded once for every query), `pair` the bound of the side
// held against the other side's entries (|a − b| is symmetric).
template <class Pair>
__attribute__((target("avx512f,avx512bw,avx512vnni,avx2"), always_inline)) inline void bounds256_avx512(
    const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, float* out, std::size_t stride,
    const Pair& pair) {
  __m512i r[4];
  if (nq == 1) {
#pragma GCC unroll 4
    for (int k = 0; k < 4; ++k) r[k] = _mm512_loadu_si512(pq + 64 * k);
    for (std::size_t c = 0; c < ncodes; ++c) out[c] = pair(r, pa + 256 * c);
    return;
  }
  for (std::size_t c = 0; c < ncodes; ++c) {
#pragma GCC unroll 4
    for (int k = 0; k < 4; ++k) r[k] = _mm512_loadu_si512(pa + 256 * c + 64 * k);
    for (int q = 0; q < nq; ++q)
      out[static_cast<std::size_t>(q) * stride + c] = pair(r, pq + static_cast<std::ptrdiff_t>(q) * 256);
  }
}

struct WeightedPair256 {
  __m512i w[4];  // the 7-bit weights
  float scale;   // the weight of one step
  __attribute__((target("avx512f,avx512bw,avx512vnni,avx2"), always_inline)) float operator()(
      const __m512i* a, const std::uint8_t* b) const {
    return scale * static_cast<float>(weighted256_avx512(a, b, w));
  }
};

__attribute__((target("avx512f,avx512bw,avx512vnni,avx2"))) void many_weighted_profiles_avx512(
    const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, const std::uint8_t* wq, int n,
    float scale, float* out, std::size_t stride) {
  if (n != 256) return many_weighted_profiles_avx2(pa, ncodes, pq, nq, wq, n, scale, out, stride);
  WeightedPair256 pair;
#pragma GCC unroll 4
  for (int k = 0; k < 4; ++k) pair.w[k] = _mm512_loadu_si512(wq + 64 * k);
  pair.scale = scale;
  bounds256_avx512(pa, ncodes, pq, nq, out, stride, pair);
}

// The sum of |a − b| over 256 profile entries (a in 8 registers).
__attribute__((target("avx2"), always_inline)) inline int profile256_avx2(const __m256i* a, const std::uint8_t* pb) {
  const __m256i* b = reinterpret_cast<const __m256i*>(pb);
  const __m256i s01 =
      _mm256_add_epi64(_mm256_sad_epu8(a[0], _mm256_loadu_si256(b)), _mm256_sad_epu8(a[1], _mm256_loadu_si256(b + 1)));
  const __m256i s23 = _mm256_add_epi64(_mm256_sad_epu8(a[2], _mm256_loadu_si256(b + 2)),
                                       _mm256_sad_epu8(a[3], _mm256_loadu_si256(b + 3)));
  const __m256i s45 = _mm256_add_epi64(_mm256_sad_epu8(a[4], _mm256_loadu_si256(b + 4)),
                                       _mm256_sad_epu8(a[5], _mm256_loadu_si256(b + 5)));
  const __m256i s67 = _mm256_add_epi64(_mm256_sad_epu8(a[6], _mm256_loadu_si256(b + 6)),
                                       _mm256_sad_epu8(a[7], _mm256_loadu_si256(b + 7)));
  return lane_sum_avx2(_mm256_add_epi64(_mm256_add_epi64(s01, s23), _mm256_add_epi64(s45, s67)));
}

// Each code's profile is loaded once into 8 registers for all the queries; one query alone stays in the registers
// instead, and the codes stream past it.
__attribute__((target("avx2"))) void many_profiles_avx2(const std::uint8_t* pa, std::size_t ncodes,
                                                        const std::uint8_t* pq, int nq, int n, float* out,
                                                        std::size_t stride) {
  if (n != 256) {  // (its own loop: through bounds_pair_by_pair the weighted search measured 5 % slower: layout)
    for (std::size_t c = 0; c < ncodes; ++c)
      for (int q = 0; q < nq; ++q)
        out[static_cast<std::size_t>(q) * stride + c] = static_cast<float>(
            profile_l1_avx2(pa + c * static_cast<std::size_t>(n), pq + static_cast<std::ptrdiff_t>(q) * n, n));
    return;
  }
  __m256i r[8];
  if (nq == 1) {
#pragma GCC unroll 8
    for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pq) + k);
    for (std::size_t c = 0; c < ncodes; ++c) out[c] = static_cast<float>(profile256_avx2(r, pa + 256 * c));
    return;
  }
  for (std::size_t c = 0; c < ncodes; ++c) {
#pragma GCC unroll 8
    for (int k = 0; k < 8; ++k) r[k] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pa + 256 * c) + k);
    for (int q = 0; q < nq; ++q)
      out[static_cast<std::size_t>(q) * stride + c] =
          static_cast<float>(profile256_avx2(r, pq + static_cast<std::ptrdiff_t>(q) * 256));
  }
}

// AVX-512 BW: VPSADBW on 64 entries at a time (the AVX2 pass above took ~10 % of the plain search on real codes).
__attribute__((target("avx512f,avx512bw,avx2"), always_inline)) inline int profile256_avx512(const __m512i* a,
                                                                                             const std::uint8_t* pb) {
  const __m512i s = _mm512_add_epi64(_mm512_add_epi64(_mm512_sad_epu8(a[0], _mm512_loadu_si512(pb)),
                                                      _mm512_sad_epu8(a[1], _mm512_loadu_si512(pb + 64))),
                                     _mm512_add_epi64(_mm512_sad_epu8(a[2], _mm512_loadu_si512(pb + 128)),
                                                      _mm512_sad_epu8(a[3], _mm512_loadu_si512(pb + 192))));
  // (maskz extracts: GCC 12 warns on the undefined pass-through operand of the plain forms.)
  const __m256i h =
      _mm256_add_epi64(_mm512_maskz_extracti64x4_epi64(0xff, s, 0), _mm512_maskz_extracti64x4_epi64(0xff, s, 1));
  return lane_sum_avx2(h);
}

struct PlainPair256 {
  __attribute__((target("avx512f,avx512bw,avx2"), always_inline)) float operator()(const __m512i* a,
                                                                                   const std::uint8_t* b) const {
    return static_cast<float>(profile256_avx512(a, b));
  }
};

// (Dispatched with the weighted one's VNNI test: the shared block loop is compiled for it.)
__attribute__((target("avx512f,avx512bw,avx512vnni,avx2"))) void many_profiles_avx512(
    const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, int n, float* out, std::size_t stride) {
  if (n != 256) return many_profiles_avx2(pa, ncodes, pq, nq, n, out, stride);
  bounds256_avx512(pa, ncodes, pq, nq, out, stride, PlainPair256{});
}

#endif

using WeightedShiftKernel = float (*)(const std::uint64_t*, const std::uint64_t*, int, int, const float*, float);

// The weighted kernels stop once a partial sum, rounded as the result would be, exceeds `cutoff` (+inf: never):
// the weights are non-negative and rounding is monotone, so the full sum could only be larger.
float weighted_shift_portable(const std::uint64_t* a, const std::uint64_t* b, int words, int off, const float* w,
                              float cutoff) {
  double sum = 0;
  for (int i = 0; i < words; ++i) {
    std::uint64_t x = a[i < off ? i - off + words : i - off] ^ b[i];  // 0 ≤ off < words
    const float* ww = w + static_cast<std::size_t>(i) * 64;
    while (x) {
      sum += ww[std::countr_zero(x)];
      x &= x - 1;
    }
    if (i % 8 == 7 && static_cast<float>(sum) > cutoff) break;
  }
  return static_cast<float>(sum);
}

#if defined(__x86_64__)
// Masked adds: each 16-bit slice of a XOR word selects which of 16 weights to add (no bit loop, no branches).
// AVX2: each 32-bit half of a XOR word, broadcast, selects 8 weights at a time by compare against one-bit masks.
__attribute__((target("avx2"))) inline float lane_total_avx2(__m256 acc0, __m256 acc1) {
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, _mm256_add_ps(acc0, acc1));
  double sum = 0;
  for (const float v : lanes) sum += v;
  return static_cast<float>(sum);
}

// The 8 weights at ww whose bit of m (one bit per lane) is set in v, others 0.
__attribute__((target("avx2"))) inline __m256 select_weights(__m256i v, __m256i m, const float* ww) {
  return _mm256_and_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(v, m), m)), _mm256_loadu_ps(ww));
}

__attribute__((target("avx2"))) float weighted_shift_avx2(const std::uint64_t* a, const std::uint64_t* b, int words,
                                                          int off, const float* w, float cutoff) {
  __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
  const __m256i m0 = _mm256_setr_epi32(1 << 0, 1 << 1, 1 << 2, 1 << 3, 1 << 4, 1 << 5, 1 << 6, 1 << 7);
  const __m256i m1 = _mm256_slli_epi32(m0, 8), m2 = _mm256_slli_epi32(m0, 16), m3 = _mm256_slli_epi32(m0, 24);
  for (int i = 0; i < words; ++i) {
    const std::uint64_t x = a[i < off ? i - off + words : i - off] ^ b[i];
    if (x) {
      const float* ww = w + static_cast<std::size_t>(i) * 64;
      for (int h = 0; h < 2; ++h, ww += 32) {
        const __m256i v = _mm256_set1_epi32(static_cast<int>(static_cast<std::uint32_t>(x >> (32 * h))));
        acc0 = _mm256_add_ps(acc0, select_weights(v, m0, ww));
        acc1 = _mm256_add_ps(acc1, select_weights(v, m1, ww + 8));
        acc0 = _mm256_add_ps(acc0, select_weights(v, m2, ww + 16));
        acc1 = _mm256_add_ps(acc1, select_weights(v, m3, ww + 24));
      }
    }
    if (i % 8 == 7 && i + 1 < words && lane_total_avx2(acc0, acc1) > cutoff) break;
  }
  return lane_total_avx2(acc0, acc1);
}

__attribute__((target("avx512f"))) inline float lane_total(__m512 acc0, __m512 acc1) {
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, _mm512_add_ps(acc0, acc1));
  double sum = 0;
  for (const float v : lanes) sum += v;
  return static_cast<float>(sum);
}

__attribute__((target("avx512f"))) float weighted_shift_avx512(const std::uint64_t* a, const std::uint64_t* b,
                                                               int words, int off, const float* w, float cutoff) {
  __m512 acc0 = _mm512_setzero_ps(), acc1 = _mm512_setzero_ps();
  for (int i = 0; i < words; ++i) {
    const std::uint64_t x = a[i < off ? i - off + words : i - off] ^ b[i];
    if (x) {
      const float* ww = w + static_cast<std::size_t>(i) * 64;
      acc0 = _mm512_mask_add_ps(acc0, static_cast<__mmask16>(x), acc0, _mm512_loadu_ps(ww));
      acc1 = _mm512_mask_add_ps(acc1, static_cast<__mmask16>(x >> 16), acc1, _mm512_loadu_ps(ww + 16));
      acc0 = _mm512_mask_add_ps(acc0, static_cast<__mmask16>(x >> 32), acc0, _mm512_loadu_ps(ww + 32));
      acc1 = _mm512_mask_add_ps(acc1, static_cast<__mmask16>(x >> 48), acc1, _mm512_loadu_ps(ww + 48));
    }
    if (i % 16 == 15 && i + 1 < words && lane_total(acc0, acc1) > cutoff) break;
  }
  return lane_total(acc0, acc1);
}
#endif

using ColumnWeightedKernel = float (*)(const std::uint64_t*, const std::uint64_t*, const GarmentCodeLayout&, int,
                                       const float*);

float column_weighted_portable(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& l, int shift,
                               const float* v) {
  std::vector<int> count(static_cast<std::size_t>(l.bits_per_sector()));
  column_mismatch_counts(a, b, l, shift, count.data());
  float sum = 0;
  for (int j = 0; j < l.bits_per_sector(); ++j) sum += v[j] * static_cast<float>(count[static_cast<std::size_t>(j)]);
  return sum;
}

using SectorCountsKernel = void (*)(const std::uint64_t*, const GarmentCodeLayout&, std::uint8_t*);

void sector_counts_portable(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out) {
  // Eight columns at a time: a byte of a word, spread to one bit per byte of a uint64 (table), summed over the
  // sectors. Counts ≤ Φ ≤ 255 never carry into the next byte. (It is per query: the bit loop cost microseconds.)
  static const std::array<std::uint64_t, 256> spread = [] {
    std::array<std::uint64_t, 256> t{};
    for (int v = 0; v < 256; ++v)
      for (int k = 0; k < 8; ++k)
        if ((v >> k) & 1) t[static_cast<std::size_t>(v)] |= std::uint64_t{1} << (8 * k);
    return t;
  }();
  const int n = layout.bits_per_sector(), wps = layout.words_per_sector();
  for (int w = 0; w < wps; ++w)
    for (int k = 0; k < 8 && w * 64 + 8 * k < n; ++k) {
      std::uint64_t acc = 0;
      for (int s = 0; s < layout.sectors; ++s)
        acc += spread[(code[static_cast<std::size_t>(s) * wps + w] >> (8 * k)) & 0xff];
      const int j = w * 64 + 8 * k;
      for (int b = 0; b < 8 && j + b < n; ++b) out[j + b] = static_cast<std::uint8_t>(acc >> (8 * b));
    }
}

#if defined(__x86_64__)
__attribute__((target("avx512f,avx512bw"))) float column_weighted_avx512(const std::uint64_t* a, const std::uint64_t* b,
                                                                         const GarmentCodeLayout& l, int shift,
                                                                         const float* v) {
  if (l.sectors != 16 || l.words_per_sector() != 4 || l.bits_per_sector() != 256)
    return column_weighted_portable(a, b, l, shift, v);
  // c[g] byte k = how many sectors differ in column 64g + k (≤ 16: no overflow).
  const __m512i one = _mm512_set1_epi8(1);
  __m512i c[4] = {_mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512()};
  const int s = ((shift % 16) + 16) % 16;
#pragma GCC unroll 16
  for (int sector = 0; sector < 16; ++sector) {
    const std::uint64_t* as = a + ((sector - s) & 15) * 4;
    const std::uint64_t* bs = b + sector * 4;
#pragma GCC unroll 4
    for (int g = 0; g < 4; ++g) c[g] = _mm512_mask_add_epi8(c[g], static_cast<__mmask64>(as[g] ^ bs[g]), c[g], one);
  }
  // Counts to floats times the column weights (maskz forms with every lane set: GCC 12 warns on the plain forms'
  // undefined pass-through operand).
  __m512 acc0 = _mm512_setzero_ps(), acc1 = _mm512_setzero_ps();
#pragma GCC unroll 4
  for (int g = 0; g < 4; ++g) {
    const __m512i bytes = c[g];
    const __m512 f0 = _mm512_maskz_cvtepi32_ps(
        0xffff, _mm512_maskz_cvtepu8_epi32(0xffff, _mm512_maskz_extracti32x4_epi32(0xf, bytes, 0)));
    const __m512 f1 = _mm512_maskz_cvtepi32_ps(
        0xffff, _mm512_maskz_cvtepu8_epi32(0xffff, _mm512_maskz_extracti32x4_epi32(0xf, bytes, 1)));
    const __m512 f2 = _mm512_maskz_cvtepi32_ps(
        0xffff, _mm512_maskz_cvtepu8_epi32(0xffff, _mm512_maskz_extracti32x4_epi32(0xf, bytes, 2)));
    const __m512 f3 = _mm512_maskz_cvtepi32_ps(
        0xffff, _mm512_maskz_cvtepu8_epi32(0xffff, _mm512_maskz_extracti32x4_epi32(0xf, bytes, 3)));
    acc0 = _mm512_fmadd_ps(f0, _mm512_loadu_ps(v + 64 * g), acc0);
    acc1 = _mm512_fmadd_ps(f1, _mm512_loadu_ps(v + 64 * g + 16), acc1);
    acc0 = _mm512_fmadd_ps(f2, _mm512_loadu_ps(v + 64 * g + 32), acc0);
    acc1 = _mm512_fmadd_ps(f3, _mm512_loadu_ps(v + 64 * g + 48), acc1);
  }
  return lane_total(acc0, acc1);
}

// AVX2: each 32-bit half of a XOR word spread to 32 bytes (byte i = bit i: its byte broadcast by VPSHUFB, tested
// against a one-bit mask), subtracted from byte counters (a set bit compares to −1).
__attribute__((target("avx2,fma"))) float column_weighted_avx2(const std::uint64_t* a, const std::uint64_t* b,
                                                               const GarmentCodeLayout& l, int shift, const float* v) {
  if (l.sectors != 16 || l.words_per_sector() != 4 || l.bits_per_sector() != 256)
    return column_weighted_portable(a, b, l, shift, v);
  const __m256i spread =
      _mm256_setr_epi8(0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3);
  const __m256i bits = _mm256_set1_epi64x(static_cast<long long>(0x8040201008040201ULL));
  // c[h] byte i = how many sectors differ in column 32h + i (≤ 16).
  __m256i c[8];
  for (__m256i& x : c) x = _mm256_setzero_si256();
  const int s = ((shift % 16) + 16) % 16;
  for (int sector = 0; sector < 16; ++sector) {
    const std::uint64_t* as = a + ((sector - s) & 15) * 4;
    const std::uint64_t* bs = b + sector * 4;
#pragma GCC unroll 4
    for (int g = 0; g < 4; ++g) {
      const std::uint64_t x = as[g] ^ bs[g];
#pragma GCC unroll 2
      for (int h = 0; h < 2; ++h) {
        const __m256i y =
            _mm256_shuffle_epi8(_mm256_set1_epi32(static_cast<int>(static_cast<std::uint32_t>(x >> (32 * h)))), spread);
        c[2 * g + h] = _mm256_sub_epi8(c[2 * g + h], _mm256_cmpeq_epi8(_mm256_and_si256(y, bits), bits));
      }
    }
  }
  __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
  for (int h = 0; h < 8; ++h) {
    const __m128i lo = _mm256_castsi256_si128(c[h]), hi = _mm256_extracti128_si256(c[h], 1);
    const float* w = v + 32 * h;
    acc0 = _mm256_fmadd_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(lo)), _mm256_loadu_ps(w), acc0);
    acc1 = _mm256_fmadd_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_unpackhi_epi64(lo, lo))), _mm256_loadu_ps(w + 8),
                           acc1);
    acc0 = _mm256_fmadd_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(hi)), _mm256_loadu_ps(w + 16), acc0);
    acc1 = _mm256_fmadd_ps(_mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_unpackhi_epi64(hi, hi))),
                           _mm256_loadu_ps(w + 24), acc1);
  }
  return lane_total_avx2(acc0, acc1);
}

// sector_count_profile of a layout with 256 cells per sector (4 words): one masked byte add per word into four
// 64-column byte counters.
__attribute__((target("avx512f,avx512bw"))) void sector_counts_avx512(const std::uint64_t* code,
                                                                      const GarmentCodeLayout& layout,
                                                                      std::uint8_t* out) {
  if (layout.words_per_sector() != 4 || layout.bits_per_sector() != 256 || layout.sectors > 255) {
    sector_counts_portable(code, layout, out);
    return;
  }
  const int sectors = layout.sectors;
  const __m512i one = _mm512_set1_epi8(1);
  __m512i c[4] = {_mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512()};
  for (int sector = 0; sector < sectors; ++sector)
#pragma GCC unroll 4
    for (int g = 0; g < 4; ++g)
      c[g] = _mm512_mask_add_epi8(c[g], static_cast<__mmask64>(code[sector * 4 + g]), c[g], one);
  for (int g = 0; g < 4; ++g) _mm512_storeu_si512(out + 64 * g, c[g]);
}
#endif

// staged_min_shift_distance, portable.
int staged_portable(const std::uint64_t* a_gm, const std::uint64_t* b_gm2, const std::uint8_t* pa,
                    const std::uint8_t* pb, const int* order, int lim, int* arg, int* d) {
  constexpr int kSectors = 16;
  int pg[4];
  group_profile_portable(pa, pb, 256, 4, pg);
  int total[kSectors] = {};
  int rest = pg[0] + pg[1] + pg[2] + pg[3];
  for (int k = 0; k < 4; ++k) {
    const int g = order[k];
    rest -= pg[g];
    const std::uint64_t* a = a_gm + kSectors * g;
    const std::uint64_t* b = b_gm2 + 2 * kSectors * g;
    bool open = false;
    for (int s = 0; s < kSectors; ++s) {
      for (int f = 0; f < kSectors; ++f) total[s] += std::popcount(a[f] ^ b[f + s]);
      open = open || total[s] + rest <= lim;
    }
    if (k < 3 && !open) {
      *arg = -1;
      return -1;
    }
  }
  std::copy(total, total + kSectors, d);
  *arg = static_cast<int>(std::min_element(total, total + kSectors) - total);
  return total[*arg];
}

// The highest instruction-set level the kernels may use: 0 portable, 1 popcnt, 2 avx2, 3 avx512 (no cap; also for
// any other name).
int isa_cap_of(const char* name) {
  if (!name || !*name) return 3;
  const std::string n(name);
  if (n == "portable") return 0;
  if (n == "popcnt") return 1;
  if (n == "avx2") return 2;
  return 3;
}

struct Dispatch {
  Kernel kernel = shifts_portable;                                     // the chosen implementation
  ProfileKernel profile = profile_l1_portable;                         // the profile lower bound's implementation
  WeightedProfileKernel weighted_profile = weighted_profile_portable;  // and the weighted one's
  WeightedShiftKernel weighted_shift = weighted_shift_portable;        // eq. 4.4 at one shift
  ColumnWeightedKernel column_weighted = column_weighted_portable;     // eq. 4.4 at one shift, tied weights
  SectorCountsKernel sector_counts = sector_counts_portable;           // sector_count_profile
  WordsKernel words = words_portable;                                  // one shift's plain distance
  GroupProfileKernel group_profile = group_profile_portable;           // per-word-group profile bounds
  MixedBoundKernel mixed_bounds = mixed_bounds_portable;               // mixed bounds of every shift
  ManyProfilesKernel many_profiles = many_profiles_portable;           // one profile against several
  ManyWeightedProfilesKernel many_weighted = many_weighted_profiles_portable;  // and weighted
  LadderKernel ladder = ladder_portable;                                       // bounded_min_shift_distance
  GroupCountsKernel group_counts = group_counts_portable;                      // group_word_popcounts
  StagedShiftKernel staged = staged_portable;                                  // staged_min_shift_distance
  bool staged_fast = false;       // staged has a vector kernel (the index then prefers it to the shift ladder)
  const char* name = "portable";  // the shift kernel's name
  Dispatch() {
#if defined(__x86_64__)
    __builtin_cpu_init();
    // MRF3D_HAMMING_ISA (portable, popcnt, avx2) caps the instruction sets, so that an AVX-512 host also tests the
    // AVX2 and portable kernels (tests/CMakeLists.txt); unset, the best the CPU has.
    const int cap = hamming_isa_cap();
#define MRF3D_HAS(level, feature) (cap >= (level) && __builtin_cpu_supports(feature))
    if (MRF3D_HAS(2, "avx2")) {
      profile = profile_l1_avx2;
      weighted_profile = weighted_profile_avx2;
      weighted_shift = weighted_shift_avx2;
    }
    if (MRF3D_HAS(2, "avx2") && MRF3D_HAS(2, "fma")) column_weighted = column_weighted_avx2;
    if (MRF3D_HAS(3, "avx512f") && MRF3D_HAS(3, "avx512bw")) {
      profile = profile_l1_avx512;
      weighted_shift = weighted_shift_avx512;
      weighted_profile = weighted_profile_avx512;
      column_weighted = column_weighted_avx512;
      sector_counts = sector_counts_avx512;
    }
    if (MRF3D_HAS(3, "avx512f") && MRF3D_HAS(3, "avx512bw") && MRF3D_HAS(3, "avx512vpopcntdq")) {
      staged = staged_avx512;
      staged_fast = true;
    }
    if (MRF3D_HAS(3, "avx512f") && MRF3D_HAS(3, "avx512vpopcntdq")) {
      kernel = shifts_avx512;
      name = "avx512-vpopcntdq";
    } else if (MRF3D_HAS(2, "avx2") && MRF3D_HAS(2, "popcnt")) {
      kernel = shifts_avx2;
      name = "avx2-pshufb";
    } else if (MRF3D_HAS(1, "popcnt")) {
      kernel = shifts_popcnt;
      name = "popcnt";
    }
    if (MRF3D_HAS(1, "popcnt")) {
      ladder = ladder_popcnt;
      if (MRF3D_HAS(3, "avx512f") && MRF3D_HAS(3, "avx512vpopcntdq") && MRF3D_HAS(2, "avx2")) ladder = ladder_avx512;
      group_counts = group_counts_popcnt;
      words = words_popcnt;
    }
    if (MRF3D_HAS(2, "avx2")) {
      group_profile = group_profile_avx2;
      mixed_bounds = mixed_bounds_avx2;
      many_profiles = many_profiles_avx2;
      many_weighted = many_weighted_profiles_avx2;
      if (MRF3D_HAS(3, "avx512f") && MRF3D_HAS(3, "avx512bw") && MRF3D_HAS(3, "avx512vnni")) {
        many_weighted = many_weighted_profiles_avx512;
        many_profiles = many_profiles_avx512;
      }
    }
#undef MRF3D_HAS
#endif
  }
};

const Dispatch& dispatch() {
  static const Dispatch d;
  return d;
}

void check_size(std::size_t got, const GarmentCodeLayout& l, const char* what) {
  if (got != static_cast<std::size_t>(l.words()))
    throw Error(std::string("garment code distance: ") + what + " has " + std::to_string(got) +
                " words, the layout needs " + std::to_string(l.words()));
}

}  // namespace

void hamming_all_shifts(const std::uint64_t* a, const std::uint64_t* b2, const GarmentCodeLayout& layout, int* out) {
  dispatch().kernel(a, b2, layout.words(), layout.words_per_sector(), layout.sectors, out);
}

const char* hamming_kernel_name() { return dispatch().name; }

int hamming_isa_cap() { return isa_cap_of(std::getenv("MRF3D_HAMMING_ISA")); }

void sector_count_profile(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out) {
  dispatch().sector_counts(code, layout, out);
}

int hamming_words(const std::uint64_t* a, const std::uint64_t* b, int words) { return dispatch().words(a, b, words); }

int profile_lower_bound(const std::uint8_t* pa, const std::uint8_t* pb, int n) { return dispatch().profile(pa, pb, n); }

void group_word_popcounts(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out) {
  dispatch().group_counts(code, layout.sectors, layout.words_per_sector(), out);
}

void shifted_group_word_popcounts(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out) {
  const int sectors = layout.sectors, wps = layout.words_per_sector(), words = layout.words();
  // Shift 0, then each group's counts twice in a row and every shift a window of them (a copy, no modulo).
  group_word_popcounts(code, layout, out);
  std::vector<std::uint8_t> heap;  // only for Φ > 256 (indexes prune only with Φ ≤ 255)
  std::array<std::uint8_t, 512> local;
  std::uint8_t* twice = local.data();
  if (sectors > 256) {
    heap.resize(2 * static_cast<std::size_t>(sectors));
    twice = heap.data();
  }
  for (int g = wps - 1; g >= 0; --g) {  // from the last group: shift 0 of group g is read before it is overwritten
    std::copy_n(out + g * sectors, sectors, twice);
    std::copy_n(out + g * sectors, sectors, twice + sectors);
    for (int s = 1; s < sectors; ++s)
      std::copy_n(twice + s, sectors, out + static_cast<std::ptrdiff_t>(s) * words + g * sectors);
  }
}

int group_profile_bounds(const std::uint8_t* pa, const std::uint8_t* pb, const GarmentCodeLayout& layout, int* pg) {
  return dispatch().group_profile(pa, pb, layout.bits_per_sector(), layout.words_per_sector(), pg);
}

void mixed_count_bounds_all_shifts(const std::uint8_t* ca, const int* pg, const std::uint8_t* cqs,
                                   const GarmentCodeLayout& layout, int* out, int* out_groups) {
  dispatch().mixed_bounds(ca, pg, cqs, layout.sectors, layout.words_per_sector(), out, out_groups);
}

int bounded_min_shift_distance(const std::uint64_t* a, const std::uint64_t* b2, const GarmentCodeLayout& layout,
                               const int* lb, const int* lbg, int lim, int max_singles, int* shift,
                               std::int64_t* computed) {
  return dispatch().ladder(a, b2, layout.sectors, layout.words_per_sector(), lb, lbg, lim, max_singles, shift,
                           computed);
}

StagedShiftKernel staged_shift_kernel(const GarmentCodeLayout& layout) {
  return dispatch().staged_fast && staged_shift_distance_layout(layout) ? dispatch().staged : nullptr;
}

bool staged_shift_distance_layout(const GarmentCodeLayout& layout) {
  return layout.sectors == 16 && layout.words_per_sector() == 4;
}

void to_group_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint64_t* out) {
  const int sectors = layout.sectors, wps = layout.words_per_sector();
  for (int g = 0; g < wps; ++g)
    for (int f = 0; f < sectors; ++f) out[g * sectors + f] = code[f * wps + g];
}

void to_group_major_doubled(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint64_t* out) {
  const int sectors = layout.sectors, wps = layout.words_per_sector();
  for (int g = 0; g < wps; ++g)
    for (int f = 0; f < sectors; ++f)  // (no modulo: it took 7 % of a small database's search)
      out[g * 2 * sectors + f] = out[g * 2 * sectors + sectors + f] = code[f * wps + g];
}

int staged_min_shift_distance(const std::uint64_t* a_gm, const std::uint64_t* b_gm2, const GarmentCodeLayout& layout,
                              const std::uint8_t* pa, const std::uint8_t* pb, const int* order, int lim, int* shift,
                              int* d) {
  if (!staged_shift_distance_layout(layout))
    throw Error("staged_min_shift_distance: needs 16 sectors of 4 words, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.words_per_sector()));
  return dispatch().staged(a_gm, b_gm2, pa, pb, order, lim, shift, d);
}

void profile_lower_bounds(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, int n, float* out,
                          std::size_t stride) {
  dispatch().many_profiles(pa, ncodes, pq, nq, n, out, stride);
}

void weighted_profile_lower_bounds(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq,
                                   const std::uint8_t* wq, int n, float scale, float* out, std::size_t stride) {
  dispatch().many_weighted(pa, ncodes, pq, nq, wq, n, scale, out, stride);
}

int weighted_profile_lower_bound(const std::uint8_t* pa, const std::uint8_t* pb, const std::uint8_t* wq, int n) {
  return dispatch().weighted_profile(pa, pb, wq, n);
}

GarmentCode double_code(std::span<const std::uint64_t> b) {
  GarmentCode b2(2 * b.size());
  std::copy(b.begin(), b.end(), b2.begin());
  std::copy(b.begin(), b.end(), b2.begin() + static_cast<std::ptrdiff_t>(b.size()));
  return b2;
}

int rotation_invariant_hamming(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                               const GarmentCodeLayout& layout, int* best_shift) {
  check_size(a.size(), layout, "the first code");
  check_size(b.size(), layout, "the second code");
  const GarmentCode b2 = double_code(b);
  std::vector<int> d(static_cast<std::size_t>(layout.sectors));
  hamming_all_shifts(a.data(), b2.data(), layout, d.data());
  const auto it = std::min_element(d.begin(), d.end());
  if (best_shift) *best_shift = static_cast<int>(it - d.begin());
  return *it;
}

int hamming_at_shift(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                     const GarmentCodeLayout& layout, int shift) {
  check_size(a.size(), layout, "the first code");
  check_size(b.size(), layout, "the second code");
  const int words = layout.words(), s = ((shift % layout.sectors) + layout.sectors) % layout.sectors;
  const int off = s * layout.words_per_sector();
  int d = 0;
  for (int w = 0; w < words; ++w) d += std::popcount(a[(w - off + words) % words] ^ b[w]);
  return d;
}

float weighted_hamming_at_shift(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                                const GarmentCodeLayout& layout, int shift, std::span<const float> weights) {
  check_size(a.size(), layout, "the first code");
  check_size(b.size(), layout, "the second code");
  if (weights.size() != static_cast<std::size_t>(layout.words()) * 64)
    throw Error("weighted garment code distance: " + std::to_string(weights.size()) + " weights, the layout needs " +
                std::to_string(layout.words() * 64));
  const int s = ((shift % layout.sectors) + layout.sectors) % layout.sectors;
  return dispatch().weighted_shift(a.data(), b.data(), layout.words(), s * layout.words_per_sector(), weights.data(),
                                   std::numeric_limits<float>::infinity());
}

float bounded_weighted_hamming_at_shift(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout,
                                        int shift, const float* weights, float cutoff) {
  const int s = ((shift % layout.sectors) + layout.sectors) % layout.sectors;
  return dispatch().weighted_shift(a, b, layout.words(), s * layout.words_per_sector(), weights, cutoff);
}

std::vector<float> tied_column_weights(std::span<const float> weights, const GarmentCodeLayout& layout) {
  const int per_sector = layout.bits_per_sector(), wps = layout.words_per_sector();
  if (weights.size() != static_cast<std::size_t>(layout.words()) * 64) return {};
  std::vector<float> column(weights.begin(), weights.begin() + per_sector);
  for (int sector = 1; sector < layout.sectors; ++sector)
    for (int j = 0; j < per_sector; ++j)
      if (weights[static_cast<std::size_t>(sector) * wps * 64 + static_cast<std::size_t>(j)] !=
          column[static_cast<std::size_t>(j)])
        return {};
  return column;
}

float column_weighted_hamming_at_shift(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout,
                                       int shift, const float* column_weights) {
  return dispatch().column_weighted(a, b, layout, shift, column_weights);
}

void column_mismatch_counts(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout, int shift,
                            int* counts) {
  const int wps = layout.words_per_sector(), per_sector = layout.bits_per_sector(), sectors = layout.sectors;
  std::fill(counts, counts + per_sector, 0);
  const int s = ((shift % sectors) + sectors) % sectors;
  for (int sector = 0; sector < sectors; ++sector) {
    const int from = (sector - s + sectors) % sectors;  // R_s a: sector σ is a's σ − s
    for (int g = 0; g < wps; ++g) {
      std::uint64_t x = a[from * wps + g] ^ b[sector * wps + g];
      while (x) {
        const int j = 64 * g + std::countr_zero(x);
        x &= x - 1;
        if (j < per_sector) ++counts[j];  // (padding bits are never set; kept safe anyway)
      }
    }
  }
}

float weighted_rotation_invariant_hamming(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                                          const GarmentCodeLayout& layout, std::span<const float> weights,
                                          int* best_shift) {
  int s = 0;
  rotation_invariant_hamming(a, b, layout, &s);
  if (best_shift) *best_shift = s;
  return weighted_hamming_at_shift(a, b, layout, s, weights);
}

}  // namespace mrf3d

#include "mrf3d/garment/staged_weighted_distance.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace mrf3d {

namespace {

constexpr int kColumns = 256;  // cell columns of the 16 × 16 × 16 layout
constexpr int kShifts = 16;

bool takes_layout(const GarmentCodeLayout& l) { return l.sectors == 16 && l.bits_per_sector() == kColumns; }

std::uint32_t rotr16(std::uint32_t x, int s) { return s == 0 ? x : ((x >> s) | (x << (16 - s))) & 0xffffu; }

// The reference: every column of every shift, then the decision (no early out: the result is the same).
int staged_weighted_portable(const std::uint16_t* a_cm, const std::uint32_t* b_rot, const std::uint8_t*,
                             const std::uint8_t*, const std::int16_t* wq, const std::uint8_t*, int, const int*, int lim,
                             int* arg, int* q, int* d) {
  int plain[kShifts] = {}, weighted[kShifts] = {};
  for (int p = 0; p < kColumns / 2; ++p)
    for (int s = 0; s < kShifts; ++s) {
      const std::uint32_t x =
          (static_cast<std::uint32_t>(a_cm[2 * p]) | (static_cast<std::uint32_t>(a_cm[2 * p + 1]) << 16)) ^
          b_rot[p * kShifts + s];
      const int c0 = std::popcount(x & 0xffffu), c1 = std::popcount(x >> 16);
      plain[s] += c0 + c1;
      weighted[s] += wq[2 * p] * c0 + wq[2 * p + 1] * c1;
    }
  const int best = static_cast<int>(std::min_element(plain, plain + kShifts) - plain);
  if (weighted[best] > lim) {
    *arg = -1;
    return -1;
  }
  std::copy(plain, plain + kShifts, d);
  *arg = best;
  *q = weighted[best];
  return plain[best];
}

#if defined(__x86_64__)
__attribute__((target("avx2"), always_inline)) inline int lane_sum256(__m256i v) {
  __m128i x = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0x4e));
  x = _mm_add_epi32(x, _mm_shuffle_epi32(x, 0xb1));
  return _mm_cvtsi128_si32(x);
}

// One pair of columns against its 16 turned copies in b: the two columns' mismatch counts of every shift in the
// 16-bit halves of lane s (VPOPCNTW).
__attribute__((target("avx512f,avx512bw,avx512bitalg"), always_inline)) inline __m512i pair_counts(
    const std::uint16_t* a, const std::uint32_t* b) {
  std::uint32_t av;
  std::memcpy(&av, a, sizeof av);
  return _mm512_popcnt_epi16(_mm512_xor_si512(_mm512_set1_epi32(static_cast<int>(av)), _mm512_loadu_si512(b)));
}

// acc + the pair's counts times its two weights, added per lane (VPDPWSSD).
__attribute__((target("avx512f,avx512vnni"), always_inline)) inline __m512i add_weighted(__m512i acc, __m512i c,
                                                                                         const std::int16_t* w) {
  std::uint32_t wv;
  std::memcpy(&wv, w, sizeof wv);
  return _mm512_dpwssd_epi32(acc, c, _mm512_set1_epi32(static_cast<int>(wv)));
}

// Lane s of every vector is shift s: a pair of columns of a broadcast against b's 16 turned copies of the pair, one
// VPOPCNTW, one VPDPWSSD (times the pair's weights, added), four accumulators to break the dependency chain. Half a
// word group (16 pairs) at a time, then the test: a shift stays open while its Q so far ≤ lim − (total − the
// profile bound of the half groups done), the latter summed per half (VPDPBUSD on its 32 |Δ| bytes) and reduced
// only at the test (a code out after one half pays one small lane sum). The plain counts (ŝ) ride along.
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bitalg,avx512vnni,avx2"))) int staged_weighted_avx512(
    const std::uint16_t* a_cm, const std::uint32_t* b_rot, const std::uint8_t* pa, const std::uint8_t* pb,
    const std::int16_t* wq, const std::uint8_t* wq8, int total, const int* order, int lim, int* arg, int* q, int* d) {
  __m512i acc0 = _mm512_setzero_si512(), acc1 = acc0, acc2 = acc0, acc3 = acc0, plain0 = acc0, plain1 = acc0;
  __m256i done = _mm256_setzero_si256();
  const int open_base = lim - total;
  for (int k = 0; k < 8; ++k) {
    const int h = order[k];  // half group: pairs 16h … 16h + 15
    const std::uint16_t* a = a_cm + 32 * h;
    const std::uint32_t* b = b_rot + 16 * kShifts * h;
    const std::int16_t* w = wq + 32 * h;
#pragma GCC unroll 4
    for (int t = 0; t < 16; t += 4) {
      const __m512i c0 = pair_counts(a + 2 * t, b + kShifts * t);
      const __m512i c1 = pair_counts(a + 2 * t + 2, b + kShifts * (t + 1));
      const __m512i c2 = pair_counts(a + 2 * t + 4, b + kShifts * (t + 2));
      const __m512i c3 = pair_counts(a + 2 * t + 6, b + kShifts * (t + 3));
      acc0 = add_weighted(acc0, c0, w + 2 * t);
      acc1 = add_weighted(acc1, c1, w + 2 * t + 2);
      acc2 = add_weighted(acc2, c2, w + 2 * t + 4);
      acc3 = add_weighted(acc3, c3, w + 2 * t + 6);
      plain0 = _mm512_add_epi16(plain0, _mm512_add_epi16(c0, c1));
      plain1 = _mm512_add_epi16(plain1, _mm512_add_epi16(c2, c3));
    }
    if (k < 7) {
      const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pa + 32 * h));
      const __m256i y = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(pb + 32 * h));
      done = _mm256_dpbusd_epi32(done, _mm256_or_si256(_mm256_subs_epu8(x, y), _mm256_subs_epu8(y, x)),
                                 _mm256_loadu_si256(reinterpret_cast<const __m256i*>(wq8 + 32 * h)));
      const __m512i sum = _mm512_add_epi32(_mm512_add_epi32(acc0, acc1), _mm512_add_epi32(acc2, acc3));
      if (_mm512_cmple_epi32_mask(sum, _mm512_set1_epi32(open_base + lane_sum256(done))) == 0) {
        *arg = -1;
        return -1;
      }
    }
  }
  alignas(64) int weighted[kShifts];
  _mm512_store_si512(weighted, _mm512_add_epi32(_mm512_add_epi32(acc0, acc1), _mm512_add_epi32(acc2, acc3)));
  _mm512_storeu_si512(d, _mm512_madd_epi16(_mm512_add_epi16(plain0, plain1), _mm512_set1_epi16(1)));
  const int best = static_cast<int>(std::min_element(d, d + kShifts) - d);
  if (weighted[best] > lim) {
    *arg = -1;
    return -1;
  }
  *arg = best;
  *q = weighted[best];
  return d[best];
}
#endif

// out[p·16 + s] = rotr16 of columns 2p and 2p + 1 by s (low, high 16 bits).
void rotate_pairs_portable(const std::uint16_t* columns, std::uint32_t* out) {
  for (int p = 0; p < kColumns / 2; ++p)
    for (int s = 0; s < kShifts; ++s)
      out[p * kShifts + s] = rotr16(columns[2 * p], s) | (rotr16(columns[2 * p + 1], s) << 16);
}

#if defined(__x86_64__)
// The 16 rotations of a pair in one vector: 16-bit variable shifts right by s and left by 16 − s (VPSRLVW, VPSLLVW;
// a count of 16 gives 0).
__attribute__((target("avx512f,avx512bw"))) void rotate_pairs_avx512(const std::uint16_t* columns, std::uint32_t* out) {
  const __m512i right = _mm512_set_epi16(15, 15, 14, 14, 13, 13, 12, 12, 11, 11, 10, 10, 9, 9, 8, 8, 7, 7, 6, 6, 5, 5,
                                         4, 4, 3, 3, 2, 2, 1, 1, 0, 0);
  const __m512i left = _mm512_sub_epi16(_mm512_set1_epi16(16), right);
  for (int p = 0; p < kColumns / 2; ++p) {
    std::uint32_t pair;
    std::memcpy(&pair, columns + 2 * p, sizeof pair);
    const __m512i v = _mm512_set1_epi32(static_cast<int>(pair));
    _mm512_storeu_si512(out + kShifts * p, _mm512_or_si512(_mm512_srlv_epi16(v, right), _mm512_sllv_epi16(v, left)));
  }
}
#endif

void rotate_column_pairs(const std::uint16_t* columns, std::uint32_t* out) {
#if defined(__x86_64__)
  static const bool vector = (__builtin_cpu_init(), hamming_isa_cap() >= 3 && __builtin_cpu_supports("avx512f") &&
                                                        __builtin_cpu_supports("avx512bw"));
  if (vector) return rotate_pairs_avx512(columns, out);
#endif
  rotate_pairs_portable(columns, out);
}

StagedWeightedKernel pick_kernel() {
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (hamming_isa_cap() >= 3 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bitalg") && __builtin_cpu_supports("avx512vnni"))
    return staged_weighted_avx512;
#endif
  return nullptr;
}

StagedWeightedKernel vector_kernel() {
  static const StagedWeightedKernel k = pick_kernel();
  return k;
}

}  // namespace

void to_column_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint16_t* out) {
#if defined(__x86_64__)
  if (takes_layout(layout)) {
    // Byte k of every sector side by side (a 32 × 16 byte transpose), then bit t of those 16 bytes is column
    // 8k + t: one shift and one PMOVMSKB (SSE2) per column. (The bit loop below took ~4 µs a query.)
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(code);  // bit j of sector φ: byte 32φ + j/8
    alignas(16) std::uint8_t across[32][16];
    for (int f = 0; f < 16; ++f)
      for (int k = 0; k < 32; ++k) across[k][f] = bytes[32 * f + k];
    for (int k = 0; k < 32; ++k) {
      const __m128i x = _mm_load_si128(reinterpret_cast<const __m128i*>(across[k]));
#pragma GCC unroll 8
      for (int t = 0; t < 8; ++t)
        out[8 * k + t] = static_cast<std::uint16_t>(_mm_movemask_epi8(_mm_slli_epi64(x, 7 - t)));
    }
    return;
  }
#endif
  const int wps = layout.words_per_sector(), n = layout.bits_per_sector();
  for (int j = 0; j < n; ++j) {
    std::uint32_t column = 0;
    for (int f = 0; f < std::min(layout.sectors, 16); ++f)
      column |= static_cast<std::uint32_t>((code[f * wps + j / 64] >> (j % 64)) & 1u) << f;
    out[j] = static_cast<std::uint16_t>(column);
  }
}

void to_column_major_rotations(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint32_t* out) {
  std::uint16_t columns[kColumns];
  if (!takes_layout(layout))
    throw Error("to_column_major_rotations: needs 16 sectors of 256 cells, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.bits_per_sector()));
  to_column_major(code, layout, columns);
  rotate_column_pairs(columns, out);
}

StagedWeightedKernel staged_weighted_kernel(const GarmentCodeLayout& layout) {
  return takes_layout(layout) ? vector_kernel() : nullptr;
}

int staged_weighted_min_shift(const std::uint16_t* a_cm, const std::uint32_t* b_rot, const GarmentCodeLayout& layout,
                              const std::uint8_t* pa, const std::uint8_t* pb, const std::int16_t* wq,
                              const std::uint8_t* wq8, int total, const int* order, int lim, int* shift, int* q,
                              int* d) {
  if (!takes_layout(layout))
    throw Error("staged_weighted_min_shift: needs 16 sectors of 256 cells, the layout has " +
                std::to_string(layout.sectors) + " of " + std::to_string(layout.bits_per_sector()));
  const StagedWeightedKernel k = vector_kernel();
  return (k ? k : staged_weighted_portable)(a_cm, b_rot, pa, pb, wq, wq8, total, order, lim, shift, q, d);
}

}  // namespace mrf3d

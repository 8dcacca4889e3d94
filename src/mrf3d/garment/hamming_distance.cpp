#include "mrf3d/garment/hamming_distance.h"

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <string>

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
__attribute__((target("popcnt"))) void shifts_popcnt(const std::uint64_t* a, const std::uint64_t* b2, int words,
                                                     int wps, int sectors, int* out) {
  for (int s = 0; s < sectors; ++s) {
    const std::uint64_t* b = b2 + static_cast<std::ptrdiff_t>(s) * wps;
    long long d0 = 0, d1 = 0, d2 = 0, d3 = 0;
    int w = 0;
    for (; w + 4 <= words; w += 4) {
      d0 += __builtin_popcountll(a[w] ^ b[w]);
      d1 += __builtin_popcountll(a[w + 1] ^ b[w + 1]);
      d2 += __builtin_popcountll(a[w + 2] ^ b[w + 2]);
      d3 += __builtin_popcountll(a[w + 3] ^ b[w + 3]);
    }
    for (; w < words; ++w) d0 += __builtin_popcountll(a[w] ^ b[w]);
    out[s] = static_cast<int>(d0 + d1 + d2 + d3);
  }
}

__attribute__((target("avx512f,avx512vpopcntdq"))) void shifts_avx512(const std::uint64_t* a, const std::uint64_t* b2,
                                                                      int words, int wps, int sectors, int* out) {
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

using WeightedShiftKernel = float (*)(const std::uint64_t*, const std::uint64_t*, int, int, const float*);

float weighted_shift_portable(const std::uint64_t* a, const std::uint64_t* b, int words, int off, const float* w) {
  double sum = 0;
  for (int i = 0; i < words; ++i) {
    std::uint64_t x = a[(i - off + words) % words] ^ b[i];
    const float* ww = w + static_cast<std::size_t>(i) * 64;
    while (x) {
      sum += ww[std::countr_zero(x)];
      x &= x - 1;
    }
  }
  return static_cast<float>(sum);
}

#if defined(__x86_64__)
// Masked adds: each 16-bit slice of a XOR word selects which of 16 weights to add (no bit loop, no branches).
__attribute__((target("avx512f"))) float weighted_shift_avx512(const std::uint64_t* a, const std::uint64_t* b,
                                                               int words, int off, const float* w) {
  __m512 acc0 = _mm512_setzero_ps(), acc1 = _mm512_setzero_ps();
  for (int i = 0; i < words; ++i) {
    const std::uint64_t x = a[(i - off + words) % words] ^ b[i];
    if (!x) continue;
    const float* ww = w + static_cast<std::size_t>(i) * 64;
    acc0 = _mm512_mask_add_ps(acc0, static_cast<__mmask16>(x), acc0, _mm512_loadu_ps(ww));
    acc1 = _mm512_mask_add_ps(acc1, static_cast<__mmask16>(x >> 16), acc1, _mm512_loadu_ps(ww + 16));
    acc0 = _mm512_mask_add_ps(acc0, static_cast<__mmask16>(x >> 32), acc0, _mm512_loadu_ps(ww + 32));
    acc1 = _mm512_mask_add_ps(acc1, static_cast<__mmask16>(x >> 48), acc1, _mm512_loadu_ps(ww + 48));
  }
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, _mm512_add_ps(acc0, acc1));
  double sum = 0;
  for (const float v : lanes) sum += v;
  return static_cast<float>(sum);
}
#endif

struct Dispatch {
  Kernel kernel = shifts_portable;                                     // the chosen implementation
  ProfileKernel profile = profile_l1_portable;                         // the profile lower bound's implementation
  WeightedProfileKernel weighted_profile = weighted_profile_portable;  // and the weighted one's
  WeightedShiftKernel weighted_shift = weighted_shift_portable;        // eq. 4.4 at one shift
  const char* name = "portable";                                       // the shift kernel's name
  Dispatch() {
#if defined(__x86_64__)
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw")) {
      profile = profile_l1_avx512;
      weighted_shift = weighted_shift_avx512;
      weighted_profile = weighted_profile_avx512;
    }
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vpopcntdq")) {
      kernel = shifts_avx512;
      name = "avx512-vpopcntdq";
    } else if (__builtin_cpu_supports("popcnt")) {
      kernel = shifts_popcnt;
      name = "popcnt";
    }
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

void sector_count_profile(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out) {
  const int n = layout.bits_per_sector(), wps = layout.words_per_sector();
  std::fill(out, out + n, std::uint8_t{0});
  for (int s = 0; s < layout.sectors; ++s)
    for (int w = 0; w < wps; ++w) {
      std::uint64_t x = code[static_cast<std::size_t>(s) * wps + w];
      while (x) {
        const int j = w * 64 + std::countr_zero(x);
        x &= x - 1;
        if (j < n) ++out[j];
      }
    }
}

int profile_lower_bound(const std::uint8_t* pa, const std::uint8_t* pb, int n) { return dispatch().profile(pa, pb, n); }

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
  return dispatch().weighted_shift(a.data(), b.data(), layout.words(), s * layout.words_per_sector(), weights.data());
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

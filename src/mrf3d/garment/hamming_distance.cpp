#include "mrf3d/garment/hamming_distance.h"

#include <algorithm>
#include <bit>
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

struct Dispatch {
  Kernel kernel = shifts_portable;  // the chosen implementation
  const char* name = "portable";    // its name
  Dispatch() {
#if defined(__x86_64__)
    __builtin_cpu_init();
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
  const int words = layout.words(), s = ((shift % layout.sectors) + layout.sectors) % layout.sectors;
  const int off = s * layout.words_per_sector();
  double sum = 0;
  for (int w = 0; w < words; ++w) {
    std::uint64_t x = a[(w - off + words) % words] ^ b[w];
    const float* ww = weights.data() + static_cast<std::size_t>(w) * 64;
    while (x) {
      sum += ww[std::countr_zero(x)];
      x &= x - 1;
    }
  }
  return static_cast<float>(sum);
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

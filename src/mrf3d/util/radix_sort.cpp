#include "mrf3d/util/radix_sort.h"

#include <algorithm>
#include <array>
#include <cstddef>
#include <utility>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

constexpr int kDigits = 8;  // 8-bit digits of a 64-bit key

// Bytes in which the keys differ (a digit all keys share needs no pass).
std::uint64_t varying_bytes(const std::vector<std::uint64_t>& keys) {
  std::uint64_t any = 0, all = ~std::uint64_t{0};
  for (const std::uint64_t k : keys) {
    any |= k;
    all &= k;
  }
  return any ^ all;
}

// Bucket starts of digit d. Four interleaved count tables: keys that share a digit (most of them, in the high bytes)
// would otherwise make one long chain of increments of the same counter.
void bucket_starts(const std::uint64_t* keys, std::size_t n, int d, std::array<std::uint32_t, 256>& start) {
  std::array<std::array<std::uint32_t, 256>, 4> c{};
  const int shift = 8 * d;
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    ++c[0][(keys[i] >> shift) & 0xFF];
    ++c[1][(keys[i + 1] >> shift) & 0xFF];
    ++c[2][(keys[i + 2] >> shift) & 0xFF];
    ++c[3][(keys[i + 3] >> shift) & 0xFF];
  }
  for (; i < n; ++i) ++c[0][(keys[i] >> shift) & 0xFF];
  std::uint32_t at = 0;
  for (std::size_t b = 0; b < 256; ++b) {
    start[b] = at;
    at += c[0][b] + c[1][b] + c[2][b] + c[3][b];
  }
}

// Below this many keys std::sort is faster (keys alone: any correct sort gives the same result).
constexpr std::size_t kSmall = 256;

}  // namespace

void radix_sort(std::vector<std::uint64_t>& keys, std::vector<std::uint64_t>& scratch) {
  const std::size_t n = keys.size();
  if (n < kSmall) {
    std::sort(keys.begin(), keys.end());
    return;
  }
  const std::uint64_t vary = varying_bytes(keys);
  scratch.resize(n);
  std::array<std::uint32_t, 256> start;
  for (int d = 0; d < kDigits; ++d) {
    if (((vary >> (8 * d)) & 0xFF) == 0) continue;
    bucket_starts(keys.data(), n, d, start);
    for (const std::uint64_t k : keys) scratch[start[(k >> (8 * d)) & 0xFF]++] = k;
    keys.swap(scratch);
  }
}

void radix_sort(std::vector<std::uint64_t>& keys, std::vector<int>& values, std::vector<std::uint64_t>& key_scratch,
                std::vector<int>& value_scratch) {
  const std::size_t n = keys.size();
  if (values.size() != n) throw Error("radix_sort: keys and values differ in length");
  if (n == 0) return;
  const std::uint64_t vary = varying_bytes(keys);
  key_scratch.resize(n);
  value_scratch.resize(n);
  std::array<std::uint32_t, 256> start;
  for (int d = 0; d < kDigits; ++d) {
    if (((vary >> (8 * d)) & 0xFF) == 0) continue;
    bucket_starts(keys.data(), n, d, start);
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t to = start[(keys[i] >> (8 * d)) & 0xFF]++;
      key_scratch[to] = keys[i];
      value_scratch[to] = values[i];
    }
    keys.swap(key_scratch);
    values.swap(value_scratch);
  }
}

}  // namespace mrf3d

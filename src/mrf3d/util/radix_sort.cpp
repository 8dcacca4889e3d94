#include "mrf3d/util/radix_sort.h"

#include <algorithm>
#include <array>
#include <cstddef>
#include <utility>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

constexpr int kDigits = 8;  // 8-bit digits of a 64-bit key

// Counts of every digit in one read over the keys.
using Histograms = std::array<std::array<std::uint32_t, 256>, kDigits>;

void histograms(const std::vector<std::uint64_t>& keys, Histograms& h) {
  for (auto& d : h) d.fill(0);
  for (const std::uint64_t k : keys)
    for (int d = 0; d < kDigits; ++d) ++h[static_cast<std::size_t>(d)][(k >> (8 * d)) & 0xFF];
}

// The digits worth a pass: those where the keys do not all fall in one bucket.
template <class Pass>
void for_each_varying_digit(const std::vector<std::uint64_t>& keys, Histograms& h, Pass pass) {
  const std::size_t n = keys.size();
  for (int d = 0; d < kDigits; ++d) {
    auto& c = h[static_cast<std::size_t>(d)];
    if (c[(keys[0] >> (8 * d)) & 0xFF] == n) continue;
    std::uint32_t at = 0;
    for (auto& v : c) at += std::exchange(v, at);  // counts → bucket starts
    pass(d, c);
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
  Histograms h;
  histograms(keys, h);
  scratch.resize(n);
  for_each_varying_digit(keys, h, [&](int d, std::array<std::uint32_t, 256>& start) {
    for (const std::uint64_t k : keys) scratch[start[(k >> (8 * d)) & 0xFF]++] = k;
    keys.swap(scratch);
  });
}

void radix_sort(std::vector<std::uint64_t>& keys, std::vector<int>& values, std::vector<std::uint64_t>& key_scratch,
                std::vector<int>& value_scratch) {
  const std::size_t n = keys.size();
  if (values.size() != n) throw Error("radix_sort: keys and values differ in length");
  if (n == 0) return;
  Histograms h;
  histograms(keys, h);
  key_scratch.resize(n);
  value_scratch.resize(n);
  for_each_varying_digit(keys, h, [&](int d, std::array<std::uint32_t, 256>& start) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t to = start[(keys[i] >> (8 * d)) & 0xFF]++;
      key_scratch[to] = keys[i];
      value_scratch[to] = values[i];
    }
    keys.swap(key_scratch);
    values.swap(value_scratch);
  });
}

}  // namespace mrf3d

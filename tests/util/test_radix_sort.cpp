#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "mrf3d/util/error.h"
#include "mrf3d/util/radix_sort.h"

using namespace mrf3d;

namespace {

// Keys like the callers': a few varying bytes among constant ones, many duplicates.
std::vector<std::uint64_t> keys_like_voxels(std::size_t n, std::mt19937_64& g) {
  std::vector<std::uint64_t> k(n);
  for (auto& v : k) v = (std::uint64_t{g() % 40} << 42) | (std::uint64_t{g() % 40} << 21) | (g() % 40);
  return k;
}

}  // namespace

TEST(RadixSort, KeysEqualStdSort) {
  std::mt19937_64 g(3);
  std::vector<std::uint64_t> scratch{1, 2, 3};  // any contents
  for (const std::size_t n : {0u, 1u, 100u, 255u, 256u, 5000u, 70000u}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::vector<std::uint64_t> keys = kind == 0 ? keys_like_voxels(n, g) : std::vector<std::uint64_t>(n);
      if (kind == 1)
        for (auto& v : keys) v = g();                                 // every byte varies
      if (kind == 2) std::fill(keys.begin(), keys.end(), 0xABCDull);  // no byte varies
      std::vector<std::uint64_t> truth = keys;
      std::sort(truth.begin(), truth.end());
      radix_sort(keys, scratch);
      EXPECT_EQ(keys, truth) << "n " << n << " kind " << kind;
    }
  }
}

TEST(RadixSort, PairsAreStableSoAscendingValuesGiveThePairOrder) {
  std::mt19937_64 g(4);
  std::vector<std::uint64_t> ks;
  std::vector<int> vs;
  for (const std::size_t n : {1u, 10u, 300u, 20000u}) {
    std::vector<std::uint64_t> keys = keys_like_voxels(n, g);
    std::vector<int> values(n);
    std::iota(values.begin(), values.end(), 0);
    std::vector<std::pair<std::uint64_t, int>> truth(n);
    for (std::size_t i = 0; i < n; ++i) truth[i] = {keys[i], values[i]};
    std::sort(truth.begin(), truth.end());
    radix_sort(keys, values, ks, vs);
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(keys[i], truth[i].first) << "n " << n << " at " << i;
      ASSERT_EQ(values[i], truth[i].second) << "n " << n << " at " << i;
    }
  }
  std::vector<std::uint64_t> keys(3);
  std::vector<int> values(2);
  EXPECT_THROW(radix_sort(keys, values, ks, vs), Error);
}

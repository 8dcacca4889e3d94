#pragma once
// radix_sort: LSD radix sort of 64-bit keys (8-bit digits), stable, skipping every digit that all keys share — a
// handful of passes for keys like (distance bits, index) or packed voxel coordinates. The sorted order is the one
// std::sort / std::stable_sort by key gives, so callers that sorted with those get identical results.
#include <cstdint>
#include <vector>

namespace mrf3d {

// Inputs: keys (any order); scratch (reused buffer, any contents).
// Output: keys sorted ascending.
void radix_sort(std::vector<std::uint64_t>& keys, std::vector<std::uint64_t>& scratch);

// Inputs: keys and values of equal length; scratch buffers (reused, any contents).
// Output: (keys, values) permuted together so keys ascend; equal keys keep their input order (stable), so values
//   that ascended on input make the order that of sorting (key, value) pairs.
void radix_sort(std::vector<std::uint64_t>& keys, std::vector<int>& values, std::vector<std::uint64_t>& key_scratch,
                std::vector<int>& value_scratch);

}  // namespace mrf3d

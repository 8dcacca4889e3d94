#pragma once
// 64-bit FNV-1a over bytes, for content keys and fingerprints that must be stable across runs and hosts (unlike
// std::hash). Chain calls by passing the previous result as `h`.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace mrf3d {

inline constexpr std::uint64_t kFnv1a64Offset = 14695981039346656037ull;  // FNV-1a's offset basis

inline std::uint64_t fnv1a64(const void* data, std::size_t size, std::uint64_t h = kFnv1a64Offset) noexcept {
  const auto* b = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) h = (h ^ b[i]) * 1099511628211ull;
  return h;
}

inline std::uint64_t fnv1a64(std::string_view bytes, std::uint64_t h = kFnv1a64Offset) noexcept {
  return fnv1a64(bytes.data(), bytes.size(), h);
}

}  // namespace mrf3d

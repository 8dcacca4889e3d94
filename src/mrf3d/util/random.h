#pragma once
// The one random generator type. Every random choice in mrf3d draws from an Rng seeded by the caller (--seed),
// so the same seed gives the same output. Parallel code derives per-item generators with derive_rng.
#include <cstdint>
#include <random>

namespace mrf3d {

using Rng = std::mt19937_64;

// A generator for sub-stream `index` of `seed`, independent of thread scheduling.
inline Rng derive_rng(std::uint64_t seed, std::uint64_t index) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(index), static_cast<std::uint32_t>(index >> 32), 0x6d726633u};
  return Rng(seq);
}

}  // namespace mrf3d

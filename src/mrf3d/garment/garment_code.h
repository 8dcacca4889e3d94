#pragma once
// The binary garment code of seed Algorithm 3: N layers × R rings × Φ sectors cells, one bit each, packed into
// flat uint64 words. Bit order is sector-major: sector φ owns a block of words_per_sector() consecutive words
// holding its N·R (layer, ring) bits (bit layer·R + ring of the block, padded with zeros to whole words). A
// rotation of the garment by one sector (2π/Φ) is then a rotation of the code by words_per_sector() words, so the
// rotation-invariant distance (eq. 4.3) needs no bit shuffling: each shift reads the query at another word offset.
// (The seed concatenates "φ increasing, then r increasing"; any fixed permutation of the bits gives the same
// distances.)
#include <cstddef>
#include <cstdint>
#include <vector>

namespace mrf3d {

struct GarmentCodeLayout {
  int layers = 16;   // N: horizontal slices, top down
  int rings = 16;    // R: uniform radial rings, the outermost at the largest radius
  int sectors = 16;  // Φ: angular sectors

  int bits_per_sector() const noexcept { return layers * rings; }
  int words_per_sector() const noexcept { return (bits_per_sector() + 63) / 64; }
  int words() const noexcept { return sectors * words_per_sector(); }  // words per code
  int bits() const noexcept { return layers * rings * sectors; }       // meaningful bits per code
  // Word and bit of cell (layer, ring, sector).
  std::size_t word(int layer, int ring, int sector) const noexcept {
    return static_cast<std::size_t>(sector) * words_per_sector() + (layer * rings + ring) / 64;
  }
  int bit(int layer, int ring) const noexcept { return (layer * rings + ring) % 64; }
  // The flat bit index used by weight vectors: sector · words_per_sector() · 64 + layer · R + ring (so a weight
  // vector has words() · 64 entries; padding bits get weight 0).
  std::size_t weight_index(int layer, int ring, int sector) const noexcept {
    return static_cast<std::size_t>(sector) * words_per_sector() * 64 + layer * rings + ring;
  }
  bool operator==(const GarmentCodeLayout&) const = default;
};

// Throws mrf3d::Error unless 1 ≤ layers, rings ≤ 1024 and 1 ≤ sectors ≤ 1024.
void validate_layout(const GarmentCodeLayout& layout);

using GarmentCode = std::vector<std::uint64_t>;  // layout.words() words

// Cell (layer, ring, sector) of `code`.
inline bool code_bit(const GarmentCode& code, const GarmentCodeLayout& l, int layer, int ring, int sector) {
  return (code[l.word(layer, ring, sector)] >> l.bit(layer, ring)) & 1u;
}

// `code` turned by `shift` sectors: sector φ of the result is sector (φ − shift) mod Φ of the input.
GarmentCode rotate_sectors(const GarmentCode& code, const GarmentCodeLayout& layout, int shift);

}  // namespace mrf3d

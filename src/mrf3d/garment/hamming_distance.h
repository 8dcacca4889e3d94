#pragma once
// Distances between garment codes (seed §4.3.3).
//   eq. 4.3  D(a, b) = min_s ‖R_s a ⊕ b‖₁ over the Φ sector shifts s, where R_s a = rotate_sectors(a, s);
//   eq. 4.4  D_w(a, b) = wᵀ(R_ŝ a ⊕ b) with ŝ the shift that minimises eq. 4.3 (ties: the smallest s).
// With the sector-major layout of garment_code.h a shift is a word offset: each shift costs words() XORs and
// popcounts (AVX-512 VPOPCNTQ where the CPU has it, else an AVX2 nibble lookup, else the POPCNT instruction; chosen
// at run time). The weighted sum and the profile bounds have AVX-512 and AVX2 kernels.
// `a` is the code that is turned (a database entry); `b` stays fixed (the query), so weights are in b's frame.
#include <cstdint>
#include <span>

#include "mrf3d/garment/garment_code.h"

namespace mrf3d {

// Plain Hamming distance of every shift: out[s] = ‖R_s a ⊕ b‖₁ for s = 0 … Φ−1. `b2` is b repeated twice
// (2·words() words, see double_code), so that every shift reads one contiguous window.
void hamming_all_shifts(const std::uint64_t* a, const std::uint64_t* b2, const GarmentCodeLayout& layout, int* out);

// b followed by b again (the input of hamming_all_shifts).
GarmentCode double_code(std::span<const std::uint64_t> b);

// Eq. 4.3. Inputs: a, b with layout.words() words each. Output: the distance; *best_shift (if given) = ŝ.
// Throws mrf3d::Error if a size does not match the layout.
int rotation_invariant_hamming(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                               const GarmentCodeLayout& layout, int* best_shift = nullptr);

// ‖R_s a ⊕ b‖₁ for one shift s (any integer; taken mod Φ).
int hamming_at_shift(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                     const GarmentCodeLayout& layout, int shift);

// wᵀ(R_s a ⊕ b) for one shift; `weights` has layout.words()·64 entries indexed by GarmentCodeLayout::weight_index
// (padding bits are never set, so their weights do not matter). Throws mrf3d::Error on a size mismatch.
float weighted_hamming_at_shift(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                                const GarmentCodeLayout& layout, int shift, std::span<const float> weights);

// weighted_hamming_at_shift (no size checks; a, b: layout.words() words) with early abandoning: the same value when
// it is ≤ cutoff, otherwise some value > cutoff (the partial sum that passed it; weights are non-negative, so partial
// sums only grow).
float bounded_weighted_hamming_at_shift(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout,
                                        int shift, const float* weights, float cutoff);

// Eq. 4.4 at the shift ŝ of eq. 4.3; *best_shift (if given) = ŝ.
float weighted_rotation_invariant_hamming(std::span<const std::uint64_t> a, std::span<const std::uint64_t> b,
                                          const GarmentCodeLayout& layout, std::span<const float> weights,
                                          int* best_shift = nullptr);

// Shift-invariant profile of a code: out[j] = number of sectors whose bit j (j = layer·R + ring) is set, for the
// bits_per_sector() cells of a sector (needs Φ ≤ 255). A sector shift permutes the sectors, so it keeps the profile.
void sector_count_profile(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out);

// Σ_j |pa[j] − pb[j]| over n profile entries: a lower bound of ‖R_s a ⊕ b‖₁ for every shift s (each cell column j
// holds |pa[j] − pb[j]| unmatched bits whatever the shift). AVX-512BW / SSE2 (VPSADBW / PSADBW) kernels.
int profile_lower_bound(const std::uint8_t* pa, const std::uint8_t* pb, int n);

// Σ_j wq[j] · |pa[j] − pb[j]| with 7-bit weights wq[j] ∈ [0, 127]: with wq[j]·scale ≤ every sector's weight of cell
// column j, scale times this bounds wᵀ(R_s a ⊕ b) below for every shift s (eq. 4.4). AVX-512BW (VPMADDUBSW) kernel
// where the CPU has it.
int weighted_profile_lower_bound(const std::uint8_t* pa, const std::uint8_t* pb, const std::uint8_t* wq, int n);

// ‖a ⊕ b‖₁ over `words` words (one shift of hamming_all_shifts: b = b2 + s·words_per_sector()). POPCNT kernel.
int hamming_words(const std::uint64_t* a, const std::uint64_t* b, int words);

// Per-shift count bounds (cheap filters before a shift's exact distance): out[i] = popcount of word i
// (word_popcounts, `words` entries) or of byte i (byte_popcounts, 8·words entries) of the code. For any two codes
// and any chunk, ‖x ⊕ y‖₁ over the chunk ≥ |popcount x − popcount y|, so profile_lower_bound of a's counts against
// the doubled query's counts at offset s·words_per_sector() (words) or 8·s·words_per_sector() (bytes) bounds
// ‖R_s a ⊕ b‖₁ below for that shift s; weighted_profile_lower_bound with per-chunk minimum weights bounds eq. 4.4
// at that shift. Byte counts are the tighter (and 8× dearer) of the two.
void word_popcounts(const std::uint64_t* code, int words, std::uint8_t* out);
void byte_popcounts(const std::uint64_t* code, int words, std::uint8_t* out);

// out[s] = profile_lower_bound(ca, cq2 + s·stride, n) for s = 0 … shifts−1 (one call for a code's every shift).
void count_bounds_all_shifts(const std::uint8_t* ca, const std::uint8_t* cq2, int n, int stride, int shifts, int* out);

// Which kernel hamming_all_shifts uses on this CPU: "avx512-vpopcntdq", "avx2-pshufb", "popcnt" or "portable".
const char* hamming_kernel_name();

}  // namespace mrf3d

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
#include <vector>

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

// Weights tied over the sectors (as learn_hamming_weights makes them): the bits_per_sector() column weights of a
// per-bit weight vector (words()·64 entries, GarmentCodeLayout::weight_index) when every cell column (layer, ring)
// has one weight in all Φ sectors; empty otherwise.
std::vector<float> tied_column_weights(std::span<const float> weights, const GarmentCodeLayout& layout);

// wᵀ(R_s a ⊕ b) for weights tied over the sectors, column_weights[j] (j = layer·R + ring) for cell column j of every
// sector: Σ_j column_weights[j] · (sectors whose bit j differs). The value of weighted_hamming_at_shift with the tied
// weights up to float rounding (its terms added in another order). No size checks (a, b: layout.words() words).
// AVX-512BW kernel for the 16 × 16 × 16 layout: the 256 columns' mismatch counts as bytes (one masked byte add per
// word), then 16 multiply-adds of 16 columns, against 256 masked adds per shift in the per-bit kernel.
float column_weighted_hamming_at_shift(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout,
                                       int shift, const float* column_weights);

// Per cell column j (= layer·R + ring): counts[j] = the sectors whose bit j differs in R_s a ⊕ b (bits_per_sector()
// entries; shift any integer, taken mod Φ). The terms of column_weighted_hamming_at_shift; a portable bit loop.
void column_mismatch_counts(const std::uint64_t* a, const std::uint64_t* b, const GarmentCodeLayout& layout, int shift,
                            int* counts);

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

// Mixed per-shift bound (cheap filter before a shift's exact distance; tighter than either of its parts). The cells
// of one word group g (word g of every sector: g < words_per_sector()) hold at shift s at least
// Σ_σ |popcount a(σ, g) − popcount b(σ + s, g)| mismatches (per-word counts) and at least Σ_{j in g} |pa[j] − pb[j]|
// (the columns' sector counts, shift-invariant), so Σ_g max of the two bounds ‖R_s a ⊕ b‖₁ below.
//   group_word_popcounts: out[g·Φ + σ] = popcount of word g of sector σ (words() bytes; group-major, so that a
//     shift of one group is a rotation of Φ consecutive bytes).
//   shifted_group_word_popcounts: the same of every shift, for the fixed code b: out[s·words() + g·Φ + σ] =
//     popcount of word g of sector (σ + s) mod Φ (Φ·words() bytes).
//   group_profile_bounds: pg[g] = Σ_{j in word g} |pa[j] − pb[j]| over the bits_per_sector() profile entries;
//     returns Σ_g pg[g] (= profile_lower_bound).
//   mixed_count_bounds_all_shifts: out[s] = Σ_g out_groups[s·words_per_sector() + g] for s = 0 … Φ−1, with
//     out_groups[…] = max(pg[g], Σ_σ |ca[g·Φ + σ] − cqs[s·words() + g·Φ + σ]|) (ca from group_word_popcounts of
//     a, cqs from shifted_group_word_popcounts of b).
//   bounded_min_shift_distance (the shift ladder of one code): inputs a, b2 (b twice, as for hamming_all_shifts),
//     lb[s] and lbg[s·words_per_sector() + g] from mixed_count_bounds_all_shifts, lim. Output: when eq. 4.3's
//     D(a, b) ≤ lim, D(a, b) with *shift = ŝ (the smallest minimising shift); otherwise a value > lim (or
//     INT_MAX) with *shift = −1. The smallest-bound shift first, then the others; a shift is dropped once its
//     bound, or the exact mismatches of its word groups done so far plus the other groups' bounds, exceed
//     min(lim, the minimum so far) (at equality only a smaller shift can still become ŝ). lim = INT_MAX: the exact
//     D and ŝ whatever they are. When, after the first shift, more than max_singles others still have a bound
//     ≤ min(lim, its distance), it gives up (*shift = −2): the Φ-shift kernel is then the cheaper way.
//     *computed += shifts whose exact count was started.
// Staged exact distance, for codes of 16 sectors of 4 words (the 16 × 16 × 16 layout):
//   to_group_major: out[g·Φ + φ] = code[φ·4 + g] (word group g of every sector together; words() words), the form
//     of a; to_group_major_doubled: out[g·2Φ + t] = code[(t mod Φ)·4 + g] (the same twice over; 2·words() words),
//     the form of b;
//   staged_min_shift_distance: the distance of a to b (group-major forms) at every shift, counted one word group at
//     a time in `order` (a permutation of 0 … 3); after each group, every shift's count so far plus the profile
//     bounds of the groups still to count (group_profile_bounds of the codes' sector_count_profiles pa, pb: each
//     bounds its group's count at any shift) bounds that shift's distance from below, and once no shift's bound is
//     ≤ lim the code is rejected: returns −1 and *shift = −1. Otherwise d[s] = the distance at shift s for all 16
//     shifts (as hamming_all_shifts) and it returns the smallest, *shift its first shift. Throws mrf3d::Error for
//     another layout.
//   staged_shift_distance_layout: the layout is one the staged kernel takes;
//   staged_shift_kernel: the vector kernel behind staged_min_shift_distance (AVX-512 BW + VPOPCNTQ; the same
//     arguments without the layout, no checks), or nullptr where there is none (the index then keeps the ladder).
using StagedShiftKernel = int (*)(const std::uint64_t* a_gm, const std::uint64_t* b_gm2, const std::uint8_t* pa,
                                  const std::uint8_t* pb, const int* order, int lim, int* shift, int* d);
bool staged_shift_distance_layout(const GarmentCodeLayout& layout);
StagedShiftKernel staged_shift_kernel(const GarmentCodeLayout& layout);
void to_group_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint64_t* out);
void to_group_major_doubled(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint64_t* out);
int staged_min_shift_distance(const std::uint64_t* a_gm, const std::uint64_t* b_gm2, const GarmentCodeLayout& layout,
                              const std::uint8_t* pa, const std::uint8_t* pb, const int* order, int lim, int* shift,
                              int* d);

// AVX2 kernels for the 16 × 16 × 16 layout.
void group_word_popcounts(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out);
void shifted_group_word_popcounts(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint8_t* out);
int group_profile_bounds(const std::uint8_t* pa, const std::uint8_t* pb, const GarmentCodeLayout& layout, int* pg);
void mixed_count_bounds_all_shifts(const std::uint8_t* ca, const int* pg, const std::uint8_t* cqs,
                                   const GarmentCodeLayout& layout, int* out, int* out_groups);
int bounded_min_shift_distance(const std::uint64_t* a, const std::uint64_t* b2, const GarmentCodeLayout& layout,
                               const int* lb, const int* lbg, int lim, int max_singles, int* shift,
                               std::int64_t* computed);

// out[q·stride + c] = profile_lower_bound(pa + c·n, pq + q·n, n) for c = 0 … ncodes−1 and q = 0 … nq−1: a run of
// stored codes' profiles against several queries' (each code's profile loaded once for all of them; one query is
// held in registers instead), one call for a database block. The sums are whole numbers, exact as floats.
void profile_lower_bounds(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq, int n, float* out,
                          std::size_t stride);
// The same with weights: out[q·stride + c] = scale · weighted_profile_lower_bound(pa + c·n, pq + q·n, wq, n).
void weighted_profile_lower_bounds(const std::uint8_t* pa, std::size_t ncodes, const std::uint8_t* pq, int nq,
                                   const std::uint8_t* wq, int n, float scale, float* out, std::size_t stride);

// Which kernel hamming_all_shifts uses on this CPU: "avx512-vpopcntdq", "avx2-pshufb", "popcnt" or "portable".
const char* hamming_kernel_name();

// The highest instruction-set level the garment kernels may use, from MRF3D_HAMMING_ISA (portable 0, popcnt 1,
// avx2 2; unset or anything else 3 = the best the CPU has), so that an AVX-512 host also tests the lower kernels.
int hamming_isa_cap();

}  // namespace mrf3d

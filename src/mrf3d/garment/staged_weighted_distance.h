#pragma once
// Eq. 4.4 with a cutoff, for the weighted search (16 × 16 × 16 layout, weights tied over the sectors): decides
// whether D_w(a, b) = wᵀ(R_ŝ a ⊕ b) can still reach the k-th best, counting the mismatches of every shift at once and
// leaving part-way once no shift can.
//
// Why a column-major form: with one weight per cell column j (layer·R + ring), wᵀ(R_s a ⊕ b) = Σ_j w_j c_j(s), where
// c_j(s) counts the sectors whose bit j differs. Holding the 16 sector bits of a column in one 16-bit word turns
// c_j(s) into one popcount, and with integer weights the 16 shifts' weighted sums of two columns become one VPOPCNTW
// and one VPDPWSSD on a vector whose lane s is shift s: no lane tree, and a bound test after every few columns.
// Why only some columns: c_j(s) ≥ |pa[j] − pb[j]| (the sector counts of the two columns), with equality at every
// shift when b's column is empty or full — so those columns add exactly their profile bound, which the index's bound
// pass has already counted, and only the other columns (about half of a garment code's: the rings the surface
// crosses) can lift a shift's bound. Those go first that can lift it most. The exact float sum at ŝ stays
// column_weighted_hamming_at_shift's (the index calls it for the codes that pass).
//
// Forms:
//   to_column_major: out[j] = the Φ bits of cell column j of a stored code a (bit φ = bit j of sector φ);
//     bits_per_sector() 16-bit words.
//   to_column_major_rotations: the query b at every shift, out[p·16 + s] = columns 2p (low 16 bits) and 2p + 1 (high)
//     of b turned by s, rotr16(B_j, s) (bit ψ = bit j of sector ψ + s), so that popcount(A_j ⊕ rotr16(B_j, s)) =
//     c_j(s) of R_s a ⊕ b; bits_per_sector() / 2 · 16 32-bit words (8 KB).
//   prepare_staged_weighted_query: the query's side, StagedWeightedQuery, from b, its sector_count_profile pb and
//     integer column weights wq[j] ∈ [0, 127] (the index's 7-bit weights of its profile bound). Column pairs
//     (2p, 2p + 1) with a column that is neither empty nor full in b ("active"), in descending order of
//     Σ wq[j]·min(pb[j], 16 − pb[j]) (how far the pair's count can exceed its bound), padded with weight-0 pairs to
//     whole chunks of 16.
// staged_weighted_min_shift: a stored code (column-major a_cm and sector-major a), the query b twice over (b2, as for
//   hamming_all_shifts) and its form, a's profile pa, total = Σ_j wq[j]·|pa[j] − pb[j]| (weighted_profile_lower_bound
//   with the same weights: the index has it from its bound pass) and a limit lim ≥ 0. With Q(s) = Σ_j wq[j]·c_j(s),
//   it counts the active pairs a chunk at a time; after each chunk but the last, every shift's Q so far plus the
//   other columns' Σ wq[j]·|pa[j] − pb[j]| bounds its Q(s) from below, and once no shift's bound is ≤ lim the code is
//   rejected. Output: the code is accepted exactly when Q(ŝ) ≤ lim (ŝ: the smallest shift minimising the plain
//   distance, eq. 4.3); then it returns D(a, b), *shift = ŝ, *q = Q(ŝ) and d[s] = the plain distance of every shift
//   (hamming_all_shifts); otherwise it returns −1 with *shift = −1. Throws mrf3d::Error for another layout. With
//   weights w and wq[j]·scale ≤ w[j], scale·Q(s) ≤ wᵀ(R_s a ⊕ b).
// staged_weighted_kernel: the vector kernel behind it (AVX-512 BW + VL + BITALG + VNNI; the same arguments without
//   the layout, no checks), or nullptr where the CPU has none or MRF3D_HAMMING_ISA caps it (the index then keeps the
//   Φ-shift kernel and the column sum for every candidate).
#include <cstdint>

#include "mrf3d/garment/garment_code.h"

namespace mrf3d {

// The query's side of the staged weighted kernel (see above); about 9.5 KB.
struct StagedWeightedQuery {
  int pairs = 0;                                  // active pairs, padded to a multiple of 16
  alignas(64) std::uint32_t rotations[128 * 16];  // per active pair, in order: b's pair turned by s in lane s
  std::uint32_t weights[128];                     // per active pair: wq[2p] | wq[2p + 1] << 16 (0: padding)
  std::uint8_t pair[128];                         // per active pair: p
  alignas(64) std::uint16_t gather[8][32];        // per chunk of 16: p of each pair (the code's profile pair-words)
  std::uint32_t high[8];                          // per chunk: the pairs with p ≥ 64 (bit i: pair i of the chunk)
  alignas(32) std::uint8_t profile[8][32];        // per chunk: pb[2p], pb[2p + 1] of each pair
  alignas(32) std::uint8_t weight_bytes[8][32];   // per chunk: wq[2p], wq[2p + 1] of each pair (0: padding)
};

void to_column_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint16_t* out);
void to_column_major_rotations(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint32_t* out);
void prepare_staged_weighted_query(const std::uint64_t* code, const GarmentCodeLayout& layout, const std::uint8_t* pb,
                                   const std::uint8_t* wq, StagedWeightedQuery* out);

using StagedWeightedKernel = int (*)(const std::uint16_t* a_cm, const std::uint64_t* a, const std::uint64_t* b2,
                                     const std::uint8_t* pa, const StagedWeightedQuery* query, int total, int lim,
                                     int* shift, int* q, int* d);
StagedWeightedKernel staged_weighted_kernel(const GarmentCodeLayout& layout);
int staged_weighted_min_shift(const std::uint16_t* a_cm, const std::uint64_t* a, const std::uint64_t* b2,
                              const GarmentCodeLayout& layout, const std::uint8_t* pa, const StagedWeightedQuery& query,
                              int total, int lim, int* shift, int* q, int* d);

}  // namespace mrf3d

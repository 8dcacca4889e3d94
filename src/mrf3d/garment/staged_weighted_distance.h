#pragma once
// Eq. 4.4 with a cutoff, for the weighted search (16 × 16 × 16 layout, weights tied over the sectors): decides
// whether D_w(a, b) = wᵀ(R_ŝ a ⊕ b) can still reach the k-th best, counting the mismatches of every shift at once and
// leaving part-way once no shift can.
//
// Why a column-major form: with one weight per cell column j (layer·R + ring), wᵀ(R_s a ⊕ b) = Σ_j w_j c_j(s), where
// c_j(s) counts the sectors whose bit j differs. Holding the 16 sector bits of a column in one 16-bit word turns
// c_j(s) into one popcount, and with integer weights the 16 shifts' weighted sums of two columns become one
// VPOPCNTW and one VPDPWSSD on a vector whose lane s is shift s: no lane tree, and a bound test after every group of
// columns. The exact float sum at ŝ stays column_weighted_hamming_at_shift's (the index calls it for codes that pass).
//
// Forms:
//   to_column_major: out[j] = the Φ bits of cell column j of a stored code a (bit φ = bit j of sector φ);
//     bits_per_sector() 16-bit words.
//   to_column_major_rotations: the query b at every shift, out[p·16 + s] = columns 2p (low 16 bits) and 2p + 1 (high)
//     of b turned by s, rotr16(B_j, s) (bit ψ = bit j of sector ψ + s), so that popcount(A_j ⊕ rotr16(B_j, s)) =
//     c_j(s) of R_s a ⊕ b; bits_per_sector() / 2 · 16 32-bit words (8 KB).
// staged_weighted_min_shift: a (column-major), b (rotations), their sector_count_profiles pa, pb, integer column
//   weights wq[j] ∈ [0, 127] (int16, and the same as bytes in wq8: the index's 7-bit weights of its profile bound),
//   total = Σ_j wq[j]·|pa[j] − pb[j]| (weighted_profile_lower_bound of the same weights, which the index has from its
//   bound pass) and a limit lim ≥ 0. With Q(s) = Σ_j wq[j]·c_j(s), where c_j(s) counts the sectors whose bit j
//   differs in R_s a ⊕ b, it counts the columns two layers (32 columns, half group h: columns 32h … 32h + 31) at a
//   time in `order` (a permutation of 0 … 7); after each half group but the last, every shift's Q so far plus the
//   half groups still to count' Σ_j wq[j]·|pa[j] − pb[j]| bounds its Q(s) from below (c_j(s) ≥ |pa[j] − pb[j]|),
//   and once no shift's bound is ≤ lim the code is rejected. Output: the code is accepted exactly when Q(ŝ) ≤ lim
//   (ŝ: the smallest shift minimising the plain distance, eq. 4.3); then it returns D(a, b), *shift = ŝ, *q = Q(ŝ)
//   and d[s] = the plain distance of every shift (as hamming_all_shifts); otherwise it returns −1 with *shift = −1.
//   Throws mrf3d::Error for another layout. With weights w and wq[j]·scale ≤ w[j], scale·Q(s) ≤ wᵀ(R_s a ⊕ b).
// staged_weighted_kernel: the vector kernel behind it (AVX-512 BW + BITALG + VNNI; the same arguments without the
//   layout, no checks), or nullptr where the CPU has none or MRF3D_HAMMING_ISA caps it (the index then keeps the
//   Φ-shift kernel and the column sum for every candidate).
#include <cstdint>

#include "mrf3d/garment/garment_code.h"

namespace mrf3d {

void to_column_major(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint16_t* out);
void to_column_major_rotations(const std::uint64_t* code, const GarmentCodeLayout& layout, std::uint32_t* out);

using StagedWeightedKernel = int (*)(const std::uint16_t* a_cm, const std::uint32_t* b_rot, const std::uint8_t* pa,
                                     const std::uint8_t* pb, const std::int16_t* wq, const std::uint8_t* wq8,
                                     int total, const int* order, int lim, int* shift, int* q, int* d);
StagedWeightedKernel staged_weighted_kernel(const GarmentCodeLayout& layout);
int staged_weighted_min_shift(const std::uint16_t* a_cm, const std::uint32_t* b_rot, const GarmentCodeLayout& layout,
                              const std::uint8_t* pa, const std::uint8_t* pb, const std::int16_t* wq,
                              const std::uint8_t* wq8, int total, const int* order, int lim, int* shift, int* q,
                              int* d);

}  // namespace mrf3d

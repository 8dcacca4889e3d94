#pragma once
// HammingIndex: a flat (brute-force) index of garment codes under the rotation-invariant Hamming distance, FAISS
// style: add codes with ids, search the k nearest for a batch of queries, reset, save / load. Codes are stored in
// one flat uint64 array (ntotal × words). Optionally it carries learned per-bit weights (eq. 4.4) and a free-form
// metadata string (how the codes were made, e.g. JSON of the feature options).
//
// Search: for every stored code a, the distances of all Φ shifts of a against the query (hamming_all_shifts),
// ŝ = argmin; plain distance = that minimum (eq. 4.3), weighted distance = wᵀ(R_ŝ a ⊕ q) (eq. 4.4). Results are
// sorted by distance, ties by insertion order; parallel over blocks of the database, deterministic.
//
// Pruning (exact, on by default): each stored code also keeps its shift-invariant sector-count profile (256 bytes
// for 16×16×16 codes, sector_count_profile). The profile L1 distance bounds every shift's Hamming distance below
// (weighted: with the smallest weight of each cell column), so a code whose bound already reaches the k-th best
// distance found so far is skipped without the Φ-shift scan. Each block's bounds are computed first — code-major
// for blocks of 8 queries, so that a batched search(n queries) loads each code's profile once per block — and its
// k smallest-bound codes scored first, so the k-th best distance is tight early; every other code whose bound still
// admits it is then scored in slot order. Plain metric, once the heap is full: a candidate gets the mixed bound of
// every shift (mixed_count_bounds_all_shifts: per word group, the larger of its column-profile bound and its
// per-sector word-popcount bound at that shift; one AVX2 pass), and the shifts whose bound admits it get their
// exact distance word group by group, abandoned once the groups done plus the others' bounds pass min(k-th best,
// the code's minimum so far) (bounded_min_shift_distance; at equality only a smaller shift can matter). When the
// profile bound is below half the cutoff, or more than 6 shifts stay open after the first (random-like codes), the
// Φ-shift kernel is used instead. Weighted metric with weights tied over the sectors (as learn_hamming_weights
// makes them), on a CPU with AVX-512 BITALG + VNNI: a candidate goes through the staged weighted kernel
// (staged_weighted_distance.h: the codes are kept a third time, column-major; per query only the column pairs its
// profile leaves open, those that can lift the bound most first, 16 pairs at a time with every shift's 7-bit
// weighted count in one vector, out once none can reach the k-th best), and a code it keeps gets ŝ from the Φ-shift
// kernel and its exact weighted sum from the column kernel (per-column mismatch counts times the column weights,
// column_weighted_hamming_at_shift). Otherwise (no such CPU, random-like codes whose bound is far below the cutoff,
// or untied weights) ŝ must be exact whatever the cutoff, so a candidate gets the Φ-shift kernel (the ladder
// without a cutoff was measured slower on real codes), then the column kernel for tied weights, else the per-bit
// sum, stopped once it exceeds the k-th best (bounded_weighted_hamming_at_shift). The results are those of the full
// scan (tested); only the work changes, and how much depends on the data (near nothing on random codes, most of the
// database on garment codes). Profiles, group popcounts and the kernels' other orders of the codes are derived: not
// stored in the file (with AVX-512, 2.5 × the codes' memory).
// Evaluated on real shorts codes and dropped: a pivot (triangle-inequality) bound — nearest-neighbour distances
// are ~450 bits against a median of ~800 between codes, so |d(q,p) − d(p,x)| leaves 45 of the profile bound's 53
// candidates even with 32 pivots; per-shift weighted count bounds (per-word / per-byte smallest weight), which
// pruned no code the weighted profile bound kept; shift-invariant mixed bounds from sorted per-sector counts (52
// of 53 candidates left); the per-byte popcount bound of the earlier ladder (as costly per shift as the exact
// count of a word group, which the mixed bounds make decisive).
//
// File format "mrf3d.hamming-index" version 1 (util/binary_file.h container, CRC-32): layout (3 × i32), ntotal
// (u64), codes (u64 array), ids (i64 array), weights (f32 array, empty = none), metadata (string).
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "mrf3d/garment/garment_code.h"

namespace mrf3d {

// What one search did (for benchmarks).
struct HammingSearchStats {
  std::int64_t scanned = 0;  // query × stored-code pairs considered
  std::int64_t exact = 0;    // of which got their exact distance (the rest were pruned by a bound)
  std::int64_t shifts = 0;   // single-shift distances started, also those abandoned part-way (full scan: scanned × Φ)
  std::int64_t ladder = 0;   // pairs that went through the shift ladder (mixed bounds of every shift) or, where
                             // they are used, the staged kernels (plain: word group by word group; weighted: open
                             // column pairs 16 at a time; early out)
};

enum class HammingMetric {
  plain,     // eq. 4.3
  weighted,  // eq. 4.4 with the index's weights
};

class HammingIndex {
 public:
  // Throws mrf3d::Error on an invalid layout.
  explicit HammingIndex(const GarmentCodeLayout& layout = {});

  // Appends n = ids.size() codes (codes: n × words() words). Throws mrf3d::Error on a size mismatch.
  void add(std::span<const std::uint64_t> codes, std::span<const std::int64_t> ids);

  // Sets the eq. 4.4 weights: words()·64 finite non-negative values (GarmentCodeLayout::weight_index); empty
  // clears them. Throws mrf3d::Error otherwise.
  void set_weights(std::vector<float> weights);

  // Inputs: queries (nq × words() words), k ≥ 1, metric (weighted needs weights). Outputs (nq × k each, row-major;
  // rows padded with distance +inf, label −1, shift 0 when k > ntotal): distances, labels (the ids given to add),
  // shifts (ŝ of each result, optional). Throws mrf3d::Error on a size mismatch or missing weights.
  // `stats` (optional) receives the work done.
  void search(std::span<const std::uint64_t> queries, int k, std::span<float> distances, std::span<std::int64_t> labels,
              HammingMetric metric = HammingMetric::plain, std::span<int> shifts = {},
              HammingSearchStats* stats = nullptr) const;

  // Lower-bound pruning in search (default on; off = the plain full scan, e.g. as a benchmark baseline).
  void set_pruning(bool on) noexcept { pruning_ = on; }
  bool pruning() const noexcept { return pruning_; }

  void reset();  // removes every code (keeps layout, weights and metadata)

  // Writes the index atomically. Throws mrf3d::Error if it cannot be written.
  void save(const std::filesystem::path& path) const;
  // Reads an index. Throws mrf3d::InputError naming the file on a wrong format or version, a bad checksum, a
  // truncated file or inconsistent sizes.
  static HammingIndex load(const std::filesystem::path& path);

  std::int64_t ntotal() const noexcept { return static_cast<std::int64_t>(ids_.size()); }
  const GarmentCodeLayout& layout() const noexcept { return layout_; }
  int words() const noexcept { return layout_.words(); }
  const std::vector<std::uint64_t>& codes() const noexcept { return codes_; }
  const std::vector<std::int64_t>& ids() const noexcept { return ids_; }
  const std::vector<float>& weights() const noexcept { return weights_; }
  bool has_weights() const noexcept { return !weights_.empty(); }
  std::string metadata;  // free-form description of how the codes were made (saved with the index)

  static constexpr const char* kFormat = "mrf3d.hamming-index";  // container format name
  static constexpr std::uint32_t kVersion = 1;                   // container version

 private:
  GarmentCodeLayout layout_;                         // code geometry
  std::vector<std::uint64_t> codes_;                 // ntotal × words, flat
  std::vector<std::int64_t> ids_;                    // one per code
  std::vector<float> weights_;                       // words·64 or empty
  std::vector<float> column_weights_;                // bits_per_sector when weights_ are tied over the sectors
  std::vector<std::uint8_t> profiles_;               // ntotal × bits_per_sector sector counts (empty when Φ > 255)
  std::vector<std::uint8_t> quantised_min_weights_;  // per cell column: min weight over the sectors / scale, ≤ 127
  float weight_bound_scale_ = 0;                     // the weight of one quantisation step
  std::vector<std::uint8_t> group_counts_;  // ntotal × words: group_word_popcounts (the ladder; no staged kernel)
  std::vector<std::uint64_t> codes_group_major_;   // ntotal × words: to_group_major (with the staged kernel)
  std::vector<std::uint16_t> codes_column_major_;  // ntotal × bits_per_sector: to_column_major (staged weighted)
  bool pruning_ = true;                            // skip codes whose profile bound reaches the k-th best

  bool profiles_usable() const noexcept;    // Φ ≤ 255 (counts fit a byte)
  void append_profiles(std::size_t added);  // profiles of the last `added` codes
};

}  // namespace mrf3d

#pragma once
// How often each cell column (layer, ring) of the garment code disagrees between queries and database entries, at
// each entry's best shift (eq. 4.3), split by whether the entry has the query's pose. A diagnostic of what a
// weighted Hamming distance (eq. 4.4) can learn: a cell that disagrees with the right pose about as often as with
// the wrong ones carries no evidence, and weights tied per layer or ring can only help where the ratio of the two
// rates varies across layers or rings.
#include <cstdint>
#include <span>
#include <vector>

#include "mrf3d/garment/hamming_index.h"

namespace mrf3d {

struct CellMismatchRates {
  std::vector<double>
      own;  // per cell column (layer·R + ring): share of sectors whose bit differs, query vs entries of its pose
  std::vector<double> other;     // the same against entries of other poses
  std::int64_t own_pairs = 0;    // (query, entry) pairs counted in `own`
  std::int64_t other_pairs = 0;  // and in `other`
};

// Inputs: `database` (codes), `database_labels` (pose of each stored code, in insertion order), `queries`
// (n × words() words) and their poses `query_labels`; `excluded_slots` (optional, one per query, −1 = none): a
// database slot not to count for that query (a database code used as its own query). Throws mrf3d::Error on a
// size mismatch.
CellMismatchRates cell_mismatch_rates(const HammingIndex& database, std::span<const std::int64_t> database_labels,
                                      std::span<const std::uint64_t> queries,
                                      std::span<const std::int64_t> query_labels,
                                      std::span<const std::int64_t> excluded_slots = {});

}  // namespace mrf3d

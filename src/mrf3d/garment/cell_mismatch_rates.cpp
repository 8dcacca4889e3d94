#include "mrf3d/garment/cell_mismatch_rates.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

CellMismatchRates cell_mismatch_rates(const HammingIndex& database, std::span<const std::int64_t> database_labels,
                                      std::span<const std::uint64_t> queries,
                                      std::span<const std::int64_t> query_labels,
                                      std::span<const std::int64_t> excluded_slots) {
  const GarmentCodeLayout& l = database.layout();
  const std::size_t w = static_cast<std::size_t>(l.words()), n = static_cast<std::size_t>(database.ntotal());
  const std::size_t nq = query_labels.size(), cells = static_cast<std::size_t>(l.bits_per_sector());
  if (database_labels.size() != n || queries.size() != nq * w ||
      (!excluded_slots.empty() && excluded_slots.size() != nq))
    throw Error("cell_mismatch_rates: " + std::to_string(database_labels.size()) + " labels for " + std::to_string(n) +
                " codes, " + std::to_string(queries.size()) + " query words for " + std::to_string(nq) + " queries");
  // Per query: mismatching (sector, cell) counts against own-pose and other entries, then summed in query order.
  std::vector<std::vector<double>> own(nq, std::vector<double>(cells)), other(nq, std::vector<double>(cells));
  std::vector<std::int64_t> own_pairs(nq), other_pairs(nq);
  tbb::parallel_for(std::size_t{0}, nq, [&](std::size_t j) {
    const std::uint64_t* b = queries.data() + j * w;
    const GarmentCode b2 = double_code(std::span(b, w));
    std::vector<int> d(static_cast<std::size_t>(l.sectors)), counts(cells);
    for (std::size_t i = 0; i < n; ++i) {
      if (!excluded_slots.empty() && excluded_slots[j] == static_cast<std::int64_t>(i)) continue;
      const std::uint64_t* a = database.codes().data() + i * w;
      hamming_all_shifts(a, b2.data(), l, d.data());
      const int s = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
      const bool mine = database_labels[i] == query_labels[j];
      ++(mine ? own_pairs[j] : other_pairs[j]);
      column_mismatch_counts(a, b, l, s, counts.data());
      std::vector<double>& acc = mine ? own[j] : other[j];
      for (std::size_t c = 0; c < cells; ++c) acc[c] += counts[c];
    }
  });
  CellMismatchRates r;
  r.own.assign(cells, 0.0);
  r.other.assign(cells, 0.0);
  for (std::size_t j = 0; j < nq; ++j) {
    for (std::size_t c = 0; c < cells; ++c) {
      r.own[c] += own[j][c];
      r.other[c] += other[j][c];
    }
    r.own_pairs += own_pairs[j];
    r.other_pairs += other_pairs[j];
  }
  for (std::size_t c = 0; c < cells; ++c) {
    r.own[c] = r.own_pairs ? r.own[c] / (static_cast<double>(r.own_pairs) * l.sectors) : 0.0;
    r.other[c] = r.other_pairs ? r.other[c] / (static_cast<double>(r.other_pairs) * l.sectors) : 0.0;
  }
  return r;
}

}  // namespace mrf3d

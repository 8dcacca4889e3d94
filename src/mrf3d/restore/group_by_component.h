#pragma once
// group_by_component: counting sort of entries by their component, so that each component's entries can be
// gathered into blocks and processed by one matrix product each (the grouped z-step and the shortlist rescoring).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace mrf3d {

// Groups the entries e0 ≤ e < e1 of `labels` by label; entries with a negative label are left out.
// Inputs: labels (a component id in [0, k_count) or negative per entry), [e0, e1), k_count ≥ 1.
// Outputs: order holds the entry indices e, component by component, increasing within each; component k's entries
//   are order[begin[k] .. begin[k + 1]) (begin has k_count + 1 offsets). fill is scratch. The three vectors keep
//   their capacity across calls (one set per thread).
inline void group_by_component(const std::vector<std::int32_t>& labels, std::size_t e0, std::size_t e1, int k_count,
                               std::vector<std::int32_t>& begin, std::vector<std::int32_t>& fill,
                               std::vector<std::int32_t>& order) {
  begin.assign(static_cast<std::size_t>(k_count) + 1, 0);
  for (std::size_t e = e0; e < e1; ++e)
    if (labels[e] >= 0) ++begin[static_cast<std::size_t>(labels[e]) + 1];
  for (std::size_t k = 0; k < static_cast<std::size_t>(k_count); ++k) begin[k + 1] += begin[k];
  order.resize(static_cast<std::size_t>(begin.back()));
  fill.assign(begin.begin(), begin.end() - 1);
  for (std::size_t e = e0; e < e1; ++e)
    if (labels[e] >= 0)
      order[static_cast<std::size_t>(fill[static_cast<std::size_t>(labels[e])]++)] = static_cast<std::int32_t>(e);
}

}  // namespace mrf3d

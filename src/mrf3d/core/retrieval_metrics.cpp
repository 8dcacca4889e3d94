#include "mrf3d/core/retrieval_metrics.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
void check_ranking(std::span<const std::uint8_t> relevant, int num_relevant) {
  if (num_relevant < 1)
    throw Error("retrieval metrics: num_relevant must be >= 1, got " + std::to_string(num_relevant));
  const auto found = std::count_if(relevant.begin(), relevant.end(), [](std::uint8_t r) { return r != 0; });
  if (found > num_relevant)
    throw Error("retrieval metrics: the ranking holds " + std::to_string(found) +
                " relevant items but num_relevant is " + std::to_string(num_relevant));
}
}  // namespace

std::vector<PrecisionRecallPoint> compute_precision_recall(std::span<const std::uint8_t> relevant, int num_relevant) {
  check_ranking(relevant, num_relevant);
  std::vector<PrecisionRecallPoint> curve(relevant.size());
  int hits = 0;
  for (std::size_t r = 0; r < relevant.size(); ++r) {
    hits += relevant[r] != 0;
    curve[r].recall = static_cast<double>(hits) / num_relevant;
    curve[r].precision = static_cast<double>(hits) / static_cast<double>(r + 1);
  }
  return curve;
}

std::vector<double> interpolate_precision(std::span<const PrecisionRecallPoint> curve,
                                          std::span<const double> recall_levels) {
  // Running maximum of precision from the end: best[r] = max precision over points r.. end.
  std::vector<double> best(curve.size() + 1, 0.0);
  for (std::size_t r = curve.size(); r-- > 0;) best[r] = std::max(best[r + 1], curve[r].precision);
  std::vector<double> out(recall_levels.size(), 0.0);
  for (std::size_t l = 0; l < recall_levels.size(); ++l) {
    // First point whose recall reaches the level (recall is non-decreasing along the list).
    const auto it = std::lower_bound(curve.begin(), curve.end(), recall_levels[l] - 1e-12,
                                     [](const PrecisionRecallPoint& p, double v) { return p.recall < v; });
    out[l] = best[static_cast<std::size_t>(it - curve.begin())];
  }
  return out;
}

double compute_average_precision(std::span<const std::uint8_t> relevant, int num_relevant) {
  check_ranking(relevant, num_relevant);
  double sum = 0;
  int hits = 0;
  for (std::size_t r = 0; r < relevant.size(); ++r)
    if (relevant[r] != 0) sum += static_cast<double>(++hits) / static_cast<double>(r + 1);
  return sum / num_relevant;
}

double compute_ndcg(std::span<const std::uint8_t> relevant, int num_relevant) {
  check_ranking(relevant, num_relevant);
  double dcg = 0, ideal = 0;
  for (std::size_t r = 0; r < relevant.size(); ++r)
    if (relevant[r] != 0) dcg += 1.0 / std::log2(static_cast<double>(r) + 2.0);
  for (int r = 0; r < num_relevant; ++r) ideal += 1.0 / std::log2(static_cast<double>(r) + 2.0);
  return dcg / ideal;
}

}  // namespace mrf3d

#include "eval_garment_calibration_draws.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <numeric>

#include "garment_cli_common.h"
#include "mrf3d/util/error.h"

namespace mrf3d::cli {

nlohmann::json paired_comparison(const std::vector<double>& a, const std::vector<double>& b, Rng rng) {
  const std::size_t n = std::min(a.size(), b.size());
  int better = 0, worse = 0;
  std::vector<double> diff(n);
  for (std::size_t i = 0; i < n; ++i) {
    diff[i] = a[i] - b[i];
    better += diff[i] < 0;
    worse += diff[i] > 0;
  }
  std::vector<double> means;
  if (n > 0) {
    std::uniform_int_distribution<std::size_t> pick(0, n - 1);
    for (int r = 0; r < 2000; ++r) {
      double s = 0;
      for (std::size_t i = 0; i < n; ++i) s += diff[pick(rng)];
      means.push_back(s / static_cast<double>(n));
    }
    std::sort(means.begin(), means.end());
  }
  return {{"captures", n},
          {"better", better},
          {"worse", worse},
          {"same", static_cast<int>(n) - better - worse},
          {"mean_difference_m", mean_of(diff)},
          {"ci95_m", n > 0 ? nlohmann::json{means[50], means[1949]} : nlohmann::json::array()}};
}

namespace {

// One draw of one variant: which captures calibrated, and every capture's weighted error (NaN when calibrating).
struct Draw {
  std::vector<int> calibration;  // capture indices
  std::vector<double> weighted;  // per capture
  LearnedWeights weights;        // what was learned (its figures)
};

// The error of the nearest entry of `index` to capture c under `metric`.
double nearest_error(const HammingIndex& index, const CalibrationDrawsInput& in, std::size_t c, HammingMetric metric) {
  const std::size_t words = static_cast<std::size_t>(index.layout().words());
  float d = 0;
  std::int64_t label = -1;
  index.search(in.codes.subspan(c * words, words), 1, std::span(&d, 1), std::span(&label, 1), metric);
  return in.errors[c * static_cast<std::size_t>(index.ntotal()) + static_cast<std::size_t>(label)];
}

}  // namespace

nlohmann::json evaluate_calibration_draws(const CalibrationDrawsInput& in,
                                          std::span<const DomainAdaptationVariant> variants, int calibration_poses,
                                          int draws, std::uint64_t seed) {
  const HammingIndex& index = *in.index;
  const std::size_t n = in.poses.size(), entries = static_cast<std::size_t>(index.ntotal());
  const std::size_t words = static_cast<std::size_t>(index.layout().words());
  if (calibration_poses < 1 || n <= static_cast<std::size_t>(calibration_poses))
    throw Error("calibration draws: " + std::to_string(n) + " captures, need more than the " +
                std::to_string(calibration_poses) + " calibration poses (give --test-poses 0)");
  if (in.codes.size() != n * words || in.errors.size() != n * entries || in.pose_distances.size() != n * entries)
    throw Error("calibration draws: capture tables of inconsistent sizes");

  std::vector<double> plain(n);
  tbb::parallel_for(std::size_t{0}, n,
                    [&](std::size_t c) { plain[c] = nearest_error(index, in, c, HammingMetric::plain); });

  // Every (variant, draw) on its own: a seeded split, its weights, the others recognised (parallel, deterministic).
  const std::size_t V = variants.size(), R = static_cast<std::size_t>(draws);
  std::vector<Draw> all(V * R);
  tbb::parallel_for(std::size_t{0}, V * R, std::size_t{1}, [&](std::size_t job) {
    const std::size_t v = job / R, r = job % R;
    Draw& d = all[job];
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    Rng rng = derive_rng(seed, 700000 + r);  // the same splits for every variant
    std::shuffle(order.begin(), order.end(), rng);
    d.calibration.assign(order.begin(), order.begin() + calibration_poses);
    std::vector<std::uint64_t> cal_codes;
    std::vector<std::int64_t> cal_labels;
    std::vector<float> cal_distances;
    for (const int c : d.calibration) {
      const auto cs = static_cast<std::size_t>(c);
      cal_codes.insert(cal_codes.end(), in.codes.begin() + cs * words, in.codes.begin() + (cs + 1) * words);
      cal_labels.push_back(in.poses[cs]);
      cal_distances.insert(cal_distances.end(), in.pose_distances.begin() + cs * entries,
                           in.pose_distances.begin() + (cs + 1) * entries);
    }
    d.weights = learn_hamming_weights(
        index, in.db_labels, cal_codes, cal_labels, variants[v].options,
        variants[v].near_poses ? std::span<const float>(cal_distances) : std::span<const float>());
    HammingIndex weighted = index;
    weighted.set_weights(d.weights.weights);
    d.weighted.assign(n, std::numeric_limits<double>::quiet_NaN());
    std::vector<bool> calibrating(n, false);
    for (const int c : d.calibration) calibrating[static_cast<std::size_t>(c)] = true;
    for (std::size_t c = 0; c < n; ++c)
      if (!calibrating[c]) d.weighted[c] = nearest_error(weighted, in, c, HammingMetric::weighted);
  });

  nlohmann::json out = nlohmann::json::array();
  for (std::size_t v = 0; v < V; ++v) {
    std::vector<double> draw_plain, draw_weighted, sum(n, 0.0), count(n, 0.0);
    nlohmann::json per_draw = nlohmann::json::array();
    int kept_unit = 0;
    for (std::size_t r = 0; r < R; ++r) {
      const Draw& d = all[v * R + r];
      std::vector<double> p, w;
      for (std::size_t c = 0; c < n; ++c)
        if (!std::isnan(d.weighted[c])) {
          p.push_back(plain[c]);
          w.push_back(d.weighted[c]);
          sum[c] += d.weighted[c];
          count[c] += 1;
        }
      draw_plain.push_back(mean_of(p));
      draw_weighted.push_back(mean_of(w));
      kept_unit += d.weights.kept_unit;
      per_draw.push_back({{"calibration_captures", d.calibration},
                          {"mean_error_plain_m", draw_plain.back()},
                          {"mean_error_weighted_m", draw_weighted.back()},
                          {"tying", weight_tying_name(d.weights.tying)},
                          {"svm_c", d.weights.C},
                          {"kept_unit_weights", d.weights.kept_unit}});
    }
    // Per capture: its weighted error averaged over the draws that tested it, against its plain error.
    std::vector<double> capture_plain, capture_weighted;
    for (std::size_t c = 0; c < n; ++c)
      if (count[c] > 0) {
        capture_plain.push_back(plain[c]);
        capture_weighted.push_back(sum[c] / count[c]);
      }
    nlohmann::json by_draw = paired_comparison(draw_weighted, draw_plain, derive_rng(seed, 710000 + v));
    out.push_back({{"variant", variants[v].name},
                   {"draws", draws},
                   {"calibration_poses", calibration_poses},
                   {"captures", n},
                   {"mean_error_plain_m", mean_of(draw_plain)},
                   {"mean_error_weighted_m", mean_of(draw_weighted)},
                   {"draws_better", by_draw["better"]},
                   {"draws_worse", by_draw["worse"]},
                   {"draw_difference_ci95_m", by_draw["ci95_m"]},
                   {"kept_unit_draws", kept_unit},
                   {"per_capture", paired_comparison(capture_weighted, capture_plain, derive_rng(seed, 720000 + v))},
                   {"capture_error_plain_m", capture_plain},  // the captures tested at least once, in order
                   {"capture_error_weighted_m", capture_weighted},
                   {"per_draw", per_draw}});
  }
  return out;
}

}  // namespace mrf3d::cli

#pragma once
// eval garment --calibration-draws R: how much domain adaptation helps whichever calibration poses a user happens to
// pick. One split (5 calibration poses, the rest tested) decides a mean over ~30 captures by a handful of flipped
// recognitions; here the same gap captures are split R times, each draw's weights learned from n of them and
// scored on all the others. Per variant it reports the draws' mean errors, how many draws the weights improve, an
// interval over the draws, and the per-capture comparison with each capture's weighted error averaged over the
// draws that tested it (the expected effect of adaptation on that capture, not one draw's flip).
#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/learn_hamming_weights.h"
#include "mrf3d/util/random.h"

namespace mrf3d::cli {

// A way of learning the weights, as the domain-adaptation table lists it (the first is reported as "weighted").
struct DomainAdaptationVariant {
  std::string name;             // as printed
  LearnWeightsOptions options;  // how the weights are learned
  bool near_poses;              // pose distances given: positives by geodesic distance from the held point
};

// The gap captures and what a prediction of each database entry would cost.
struct CalibrationDrawsInput {
  const HammingIndex* index = nullptr;      // the database codes (each draw sets its weights on a copy)
  std::span<const std::int64_t> db_labels;  // pose of each entry, in insertion order
  std::span<const std::uint64_t> codes;     // every gap capture's code, captures × index->layout().words()
  std::vector<std::int64_t> poses;          // each capture's true pose (its nominal grasp point)
  std::vector<float> pose_distances;  // captures × entries: geodesic from the held point to the entry's grasp point
                                      // (1e3 where unreachable), what the near-pose variants learn from
  std::vector<double> errors;         // captures × entries: geodesic error [m] if that entry is the answer
};

// Paired comparison of two methods' errors on the same items (a: the candidate, b: the reference): how many items
// each wins, the mean difference a − b and its 95 % percentile-bootstrap interval (2000 resamples), so that
// "better" can be told from the noise of a few items.
nlohmann::json paired_comparison(const std::vector<double>& a, const std::vector<double>& b, Rng rng);

// Runs `draws` splits per variant: each a seeded choice of `calibration_poses` captures whose weights are learned
// as the variant says, then every other capture recognised with the plain and the weighted distance (nearest
// entry). Returns one JSON object per variant (with, per capture tested at least once, its plain error and its
// weighted error averaged over the draws, for pooling over runs). Throws mrf3d::Error (from the weight learning) on inconsistent input,
// and when there are not more captures than calibration_poses.
nlohmann::json evaluate_calibration_draws(const CalibrationDrawsInput& input,
                                          std::span<const DomainAdaptationVariant> variants, int calibration_poses,
                                          int draws, std::uint64_t seed);

}  // namespace mrf3d::cli

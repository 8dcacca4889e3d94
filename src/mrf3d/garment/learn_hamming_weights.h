#pragma once
// Domain adaptation (seed §4.4.2, eq. 4.5): per-bit weights w of the Hamming distance, learned by a ranking SVM
// from a calibration set of real (reconstructed) captures whose true database pose is known. For every
// calibration query q_j, every database code x_i of its pose and every code x_k of another pose, the constraint
// wᵀ(x̂_i ⊕ q_j) < wᵀ(x̂_k ⊕ q_j) becomes the pairwise-difference example d = (x̂_k ⊕ q_j) − (x̂_i ⊕ q_j) with label
// +1 (and −d with label −1, so that both classes exist); x̂ is a database code turned to its best shift against the
// query (eq. 4.3). liblinear's L2-regularised L2-loss SVM in the primal (solver L2R_L2LOSS_SVC, no bias) solves
// it — a squared-hinge relaxation of eq. 4.5, in place of the seed's SVM^rank cutting planes.
//
// Non-negativity: a distance needs w ≥ 0; liblinear has no bound constraints, so negative weights are clipped to 0
// after training (their count is reported). The weights are then scaled to mean 1 over the code's bits (the
// ranking is scale-invariant); if every weight clips to 0 the unit weights are returned and `fallback` is set.
//
// Towards uniform (default): an extra feature s·Σ_j d_j (s = 100) carries the uniform part α·1 of w almost free
// of the regulariser, so the SVM penalises only the deviation from uniform weights — with few calibration
// queries (seed: 5 poses) a plain ‖w‖² pulls every weight to 0 and the ranking onto a few bits (measured: worse
// than unit weights on held-out captures). C is chosen from c_grid by cross-validation over the queries
// (leave-one-out up to 5 queries, else 5 folds): each query is ranked by weights learned without it, and the C
// with the smallest mean rank of the query's own pose wins (ties: the smaller C, closer to the plain distance);
// if even that C ranks the held-out queries no better than unit weights, the unit weights are returned
// (kept_unit): with 5 calibration poses a learned metric that does not generalise within them is not used.
//
// Choosing more than C: with tying_grid the cross-validation runs over every (tying, C) pair; with
// CvCriterion::geodesic it scores a held-out query by the pose distance of its nearest entry (the evaluation's
// geodesic error) instead of the rank of its exact pose, which counts a near miss as badly as a far one.
//
// Tied sectors (default): the azimuth origin of a capture is arbitrary (where the turntable started), so a weight
// per absolute sector has no meaning; with WeightTying::cell_column the SVM learns one weight per (layer, ring),
// shared by the Φ sectors (features summed over the sectors), N·R unknowns instead of N·R·Φ; per layer or per ring
// fewer still (N or R).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "mrf3d/garment/garment_code.h"
#include "mrf3d/garment/hamming_index.h"

namespace mrf3d {

// Which bits share one weight (the azimuth origin is arbitrary, so tied modes share over the Φ sectors).
enum class WeightTying {
  per_bit,      // one weight per bit (seed)
  cell_column,  // one per (layer, ring): N·R weights
  layer,        // one per layer: N weights
  ring,         // one per ring: R weights
  layer_ring,   // one per layer plus one per ring, added: N + R weights (a bit's weight is a_layer + b_ring)
};

// What the cross-validation minimises over the held-out calibration queries.
enum class CvCriterion {
  rank,      // mean rank of the query's own pose (1 = first)
  geodesic,  // mean pose distance (pose_distances, e.g. geodesic metres) of the query's nearest entry
};

struct LearnWeightsOptions {
  double C = 10;  // SVM penalty when c_grid is empty (seed §4.5.3: C = 10)
  // C chosen by cross-validation over the queries (needs ≥ 2). C weighs the sum over thousands of pairs, so the
  // grid reaches far below 1: on real jeans captures (8 000 pairs) per-layer and per-ring weights gave the same
  // held-out errors for every C from 1e-5 to 1 (saturated); only C ≤ 1e-6 differed.
  std::vector<double> c_grid{1e-7, 1e-6, 1e-5, 1e-4, 0.001, 0.01, 0.1, 1, 10};
  double eps = 1e-4;  // liblinear stopping tolerance (0.01 stops far from the optimum at small C, measured)
  WeightTying tying = WeightTying::cell_column;  // bits sharing a weight
  bool toward_uniform = true;  // regularise w − α·1 instead of w (α free): small C keeps the plain distance
  bool keep_unit_unless_better = true;  // with c_grid: unit weights unless some C ranks held-out queries better
  int max_negatives = 0;                // per query: keep only the hardest negatives under the plain distance (0 = all)
  double relevant_radius = 0;           // with pose_distances: entries this near the query's pose are positives too
  double negative_radius = 0;  // with pose_distances: only entries farther are negatives (0 = 2·relevant_radius,
                               // or relevant_radius + graded_margin with graded pairs)
  // With c_grid: the cross-validation also chooses the tying among these (empty: `tying` only).
  std::vector<WeightTying> tying_grid;
  CvCriterion criterion = CvCriterion::rank;  // geodesic needs pose_distances
  // With pose_distances and > 0: graded pairs in place of the relevance sets — every entry i within
  // relevant_radius against every entry k at least graded_margin farther from the query's pose than i.
  double graded_margin = 0;
  // The database's own entries as training queries too (never held out, never scored): each entry against the
  // others, the entries of its pose (other materials) as positives and its database_negatives hardest other poses
  // as negatives. The materials of the database then teach which cells a change of material flips, which a few
  // calibration captures alone cannot (the gap captures' materials lie between the database's).
  bool database_queries = false;
  int database_negatives = 20;  // per database query and positive (0 = all)
};

// One (tying, C) setting of the cross-validation and its held-out scores.
struct CvSetting {
  WeightTying tying;
  double C;
  double rank;   // mean rank of the held-out query's pose
  double error;  // mean pose distance of its nearest entry (0 without pose_distances)
};

struct LearnedWeights {
  std::vector<float> weights;   // layout.words()·64 (GarmentCodeLayout::weight_index), ≥ 0, mean 1 over the bits
  int pairs = 0;                // ranking constraints (pairwise differences) given to the SVM
  int clipped = 0;              // learned weights below 0, set to 0
  bool fallback = false;        // every weight clipped: unit weights returned
  bool kept_unit = false;       // cross-validation found no C better than unit weights: unit weights returned
  double top1_plain = 0;        // calibration queries whose nearest entry has their pose, plain distance
  double top1_weighted = 0;     // the same with the learned weights
  double C = 0;                 // the penalty used for the returned weights
  double cv_rank_plain = 0;     // cross-validation: mean rank of the query's pose with unit weights (1 = first)
  double cv_rank_weighted = 0;  // the same with weights learned without that query, at the chosen C
  std::vector<double> cv_rank_per_c;             // per c_grid entry at the chosen tying (empty without the grid)
  WeightTying tying = WeightTying::cell_column;  // the tying of the returned weights
  double cv_error_plain = 0;           // cross-validation: mean pose distance of the nearest entry, unit weights
  double cv_error_weighted = 0;        // the same at the chosen setting
  std::vector<CvSetting> cv_settings;  // every (tying, C) tried, in the order tried
};

// The name of a tying as the CLI spells it (per_bit, cell_column, layer, ring, layer_ring), and back (Error).
const char* weight_tying_name(WeightTying tying);
WeightTying parse_weight_tying(const std::string& name);

// Inputs: `database` (codes; its ids are ignored), `database_labels` (pose of each stored code, in insertion
// order), `queries` (n × words() words of calibration captures), `query_labels` (their true poses), options.
// `pose_distances` (optional, queries × database, row-major): distance between each query's true pose and each
// entry's (e.g. geodesic between grasp points, metres); entries within options.relevant_radius count as right
// answers too and entries between it and negative_radius are not ranked against (near misses are not errors).
// Output: the weights and training figures. Throws mrf3d::Error on a size mismatch, an empty set, a query whose
// pose has no database code or no other pose to rank against, or a liblinear failure.
LearnedWeights learn_hamming_weights(const HammingIndex& database, std::span<const std::int64_t> database_labels,
                                     std::span<const std::uint64_t> queries, std::span<const std::int64_t> query_labels,
                                     const LearnWeightsOptions& options = {},
                                     std::span<const float> pose_distances = {});

}  // namespace mrf3d

#pragma once
// RtfIndex: the cross-domain 3D shape retrieval index of seed chapter 2 (Regression Tree Field variant), FAISS
// style: add (database models' local features) → build (train the forests) → search (a query's features → ranked
// models with scores), reset, save / load.
//
//  * Unary (§2.4): one Forest of oblique-split trees (core/forest.h; default 128 trees, depth 14) trained by
//    information gain on every database feature labelled by its model id; a leaf holds the sparse normalised
//    histogram over the N models (eq. 2.6); μ_i = mean over the trees of the leaves x_i reaches.
//  * Pairwise (§2.5): per model, its bounding box split into d³ voxels (d = 8; the seed's 4) and a small Forest
//    (8 trees, depth 8; the seed's 4 and 6) mapping a feature to the voxel of the model where a similar patch
//    lies; the voxel centre is the matched point vᵢⁿ. Two forms of the edge weights (PairwiseTerm): the default
//    rewards agreement of the matched points' distances with the query's over all pairs of query patches
//    (retrieval/distance_agreement_weights.h); `spread` is the seed's eq. 2.7, wⁿ_ij = ‖vᵢⁿ − vⱼⁿ‖ over the
//    k-nearest-keypoint graph against a chance level (PairwiseChance).
//  * Inference (§2.5.3): (λI + (1 − λ)Wⁿ) yⁿ = λμⁿ per model by conjugate gradient (core/solve_quadratic_mrf.h),
//    score sₙ = Σ_i yⁿ_i. The unary can act as the index (§2.4.3): the pairwise term re-ranks the
//    `rerank_candidates` models with the highest unary score Σ_i μ_in (default 64; 0 = all); the others follow
//    in unary order.
//    λ = 1 is RTF-unary (ranking by Σ_i μ_in).
//
// Files: format "mrf3d.rtf_index" (util/binary_file.h, versioned, CRC-32): the options, the model table, and the
// trees (LinearSplitTree::write payloads) deflate-compressed — sparse split directions (nonzeros) are mostly
// zeros and compress ~10×. Reproducible: same features, options and seed → same index for any thread count.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mrf3d/core/forest.h"
#include "mrf3d/core/solve_quadratic_mrf.h"
#include "mrf3d/core/split_proposer.h"
#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

struct RtfIndexOptions {
  int unary_trees = 128;  // trees of the unary forest
  int unary_depth = 14;   // their depth (12 in the seed; 14 measured better with 8 training scans per model)
  int voxel_grid = 8;     // d: voxels per side of a model's bounding box (d³ voxels; the seed's 4 places most of a
                          // query's 8-neighbourhood in one voxel, 8 measured better with the agreement term)
  int voxel_trees = 8;    // trees of each model's voxel forest (the seed: 4)
  int voxel_depth = 8;    // their depth (the seed: 6)
  RandomObliqueSplitOptions split{.num_directions = 32,
                                  .thresholds_per_direction = 1,
                                  .nonzeros = 8,
                                  .mean_difference_directions = 0};  // split candidates of every tree
  bool optimize_threshold = true;  // exact best threshold per direction (sort + sweep)
  int max_eval_samples = 2048;     // node samples scoring the candidates (0 = all)
  float sample_fraction = 1.0f;    // rows per unary tree, a subsample without replacement (1 = all: measured
                                   // better than 0.5 with 8 training scans; the trees then differ by their splits)
  int max_features_per_model = 0;  // keep at most this many features per model, seeded subsample (0 = all)
  int unary_dense_per_model = 0;   // dense features (add_model's extra set) per model added to the unary's data
  bool voxel_dense = true;         // the voxel forests also learn from the dense features (seed §2.5.2: all of
                                   // the model's patches), not only from its keypoints
  // Query-time defaults (search() may override λ):
  double lambda = 0.9;         // λ of H = λI + (1 − λ)V
  double unary_floor = 1e-4;   // ε: each patch's forest score μ_in enters as log(1 + μ_in / ε), the log-likelihood
                               // ratio of model n against a floor of about one leaf vote (naive-Bayes pooling
                               // of patches, as NBNN), so that a model is supported by many patches rather than
                               // a few confident ones; 0 = the seed's plain μ_in (MeanAP 0.376 → 0.432 at 1e-4)
  int neighbours = 8;          // k of the query's k-nearest-keypoint graph
  int rerank_candidates = 64;  // models re-ranked by the pairwise term (0 = all, as the seed: +1 % MeanAP on the
                               // benchmark for 3× the pairwise time; index files before stop 21 store 32)
  bool chance_normalize = true;  // divide model n's edge weights by the mean distance of two random matches in it
                                 // (its voxel histogram; times the database mean, so the scale stays), so models
                                 // whose patches fill few voxels are not favoured by chance
  bool balance_models = true;    // weight model n's unary column by F̄ / F_n (F_n: its training features), so models
                                 // with many keypoints do not collect probability mass from every query (hubs)
};

// The chance level the pairwise term's matched distances are measured against (edge weights wⁿ_ij).
enum class PairwiseChance {
  // The index's per-model scale (edge_scales_: the bounding-box diagonal, or with chance_normalize the mean
  // distance of two random matches under the model's training voxel histogram).
  model,
  // The query's own matches in model n (the default; split 1 / 2 MeanAP of rtf 0.399 / 0.388 with `model`,
  // 0.418 / 0.417 with this, rtf-unary 0.432 / 0.430): wⁿ_ij = ‖vᵢⁿ − vⱼⁿ‖ / cⁿ · ρ, cⁿ the mean distance of two of
  // the query's matched points in n (all pairs), ρ the median over the re-ranked models of cⁿ times the index's
  // scale (so the weights keep the index's magnitude). A model whose matches all fall in one voxel gets the chance
  // weight ρ on every edge instead of 0: with the index's scale such a collapsed match looks perfectly consistent.
  query,
};

// The form of the pairwise term (a search-time setting).
enum class PairwiseTerm {
  // The default: over all pairs of the query's patches, rewards models in which the matched points' distances
  // agree with the query's (retrieval/distance_agreement_weights.h), wⁿ_ij = −κ z(‖pᵢ − pⱼ‖) z(‖vᵢⁿ − vⱼⁿ‖) / (n − 1).
  distance_agreement,
  // The seed's eq. 2.7: wⁿ_ij = the matched points' distance ‖vᵢⁿ − vⱼⁿ‖ over the k-nearest-keypoint graph's edges,
  // against the chance level of PairwiseChance.
  spread,
};

// One ranked database model.
struct RetrievalHit {
  int model = -1;    // model id (order of add_model)
  double score = 0;  // sₙ (re-ranked models) or the unary score Σ_i μ_in (the rest); higher is more similar
};

// What a query cost and did.
struct RtfSearchStats {
  double unary_seconds = 0;     // routing through the unary forest
  double pairwise_seconds = 0;  // voxel matching, graph and CG
  int edges = 0;                // query graph edges
  int max_cg_iterations = 0;    // over the re-ranked models
  double max_cg_error = 0;      // worst final CG relative residual
};

class RtfIndex {
 public:
  RtfIndex() = default;  // empty; add_model + build, or load

  // Adds one database model's features (before build()).
  // Inputs: name (e.g. its file), category (relevance class), descriptors (n × dim, finite, n >= 1; every model the
  //   same dim), positions (n × 3 keypoint positions, the model's own frame).
  // Throws InputError(name, ...) on no features, mismatched rows or dimension, non-finite values; Error when built.
  // dense_descriptors / dense_positions (optional, d × dim and d × 3, d may be 0): more patches of the model (e.g.
  //   SisiFeatures::dense_*), training data for the voxel forests (options.voxel_dense) and, subsampled, the unary.
  void add_model(const std::string& name, const std::string& category, const Eigen::Ref<const RowMatrixXf>& descriptors,
                 const Points3f& positions, const RowMatrixXf& dense_descriptors = {},
                 const Points3f& dense_positions = {});

  // Trains the unary forest and the voxel forests from the added features, then drops them.
  // Throws mrf3d::Error with fewer than 2 models or bad options. progress(done, total) is called per stage step.
  void build(const RtfIndexOptions& options, Rng& rng, const std::function<void(int, int)>& progress = {});

  // Ranks every database model for one query.
  // Inputs: descriptors (n × dim(), n >= 1), positions (n × 3), k (hits returned, >= 1; at most num_models()),
  //   lambda (< 0: the index's option; 1: unary only).
  // Output: the top k hits, best first (ties by model id); stats (optional) filled.
  // Throws InputError("query", ...) on no features or a dimension mismatch; Error when not built.
  std::vector<RetrievalHit> search(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions, int k,
                                   double lambda = -1, RtfSearchStats* stats = nullptr) const;

  // Drops everything (back to empty).
  void reset();

  // Files "mrf3d.rtf_index" version 3: the header, then every tree as its own zstd frame (compact split rows),
  // decompressed and validated in parallel on load; version 2 (dense rows, one zlib stream) is still read.
  // save: throws mrf3d::Error when not built or on a failed write (atomic). load: InputError naming the file (and
  // the tree) on a truncated, corrupted, other-format or other-version file.
  void save(const std::filesystem::path& path) const;
  static RtfIndex load(const std::filesystem::path& path);

  bool built() const noexcept { return !unary_.empty(); }
  int num_models() const noexcept { return static_cast<int>(names_.size()); }
  int dim() const noexcept { return dim_; }
  const std::string& model_name(int n) const { return names_.at(static_cast<std::size_t>(n)); }
  const std::string& model_category(int n) const { return categories_.at(static_cast<std::size_t>(n)); }
  const RtfIndexOptions& options() const noexcept { return options_; }
  std::int64_t num_training_features() const noexcept { return num_training_features_; }
  // Free text stored with the index (e.g. the feature settings the application used); saved and loaded as is.
  const std::string& metadata() const noexcept { return metadata_; }
  void set_metadata(std::string text) { metadata_ = std::move(text); }
  // Overrides the stored unary floor ε for later searches (0 = plain μ); throws mrf3d::Error unless finite, >= 0.
  void set_unary_floor(double floor);
  // Where the pairwise term's chance level comes from (see PairwiseChance); a search-time setting, not stored.
  void set_pairwise_chance(PairwiseChance chance) noexcept { pairwise_chance_ = chance; }
  PairwiseChance pairwise_chance() const noexcept { return pairwise_chance_; }
  // The pairwise term's form and, for distance_agreement, its weight κ (search-time settings, not stored).
  // set_agreement_weight throws mrf3d::Error unless κ is finite and >= 0.
  void set_pairwise_term(PairwiseTerm term) noexcept { pairwise_term_ = term; }
  PairwiseTerm pairwise_term() const noexcept { return pairwise_term_; }
  void set_agreement_weight(double kappa);
  double agreement_weight() const noexcept { return agreement_weight_; }
  // Overrides the stored number of re-ranked models (0 = all); throws mrf3d::Error when negative.
  void set_rerank_candidates(int candidates);

  // Unary scores μ (n × num_models()): row i = mean leaf histogram of descriptors.row(i) over the unary trees,
  // each column times its model weight, then log(1 + μ / ε) when options().unary_floor = ε > 0.
  void unary_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, RowMatrixXf& mu) const;
  // Matched points vᵢⁿ of every query feature in model n (voxel centres, model frame).
  void match_points(int n, const Eigen::Ref<const RowMatrixXf>& descriptors, Points3f& matched) const;

 private:
  // load()'s version-3 trees: per tree a raw size and a zstd frame, decompressed and read in parallel.
  static void read_tree_frames(BinaryReader& in, RtfIndex& idx, int voxels);
  // search()'s pairwise terms: the solutions of the first C hits' systems, over the complete graph with the
  // distance-agreement weights (PairwiseTerm::distance_agreement) or over the k-nearest-keypoint graph (spread).
  void agreement_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions,
                        const RowMatrixXf& mu, const std::vector<RetrievalHit>& hits, int C,
                        const QuadraticMrfOptions& io, RtfSearchStats& st,
                        std::vector<QuadraticMrfSolution>& solved) const;
  void spread_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions, const RowMatrixXf& mu,
                     const std::vector<RetrievalHit>& hits, int C, const QuadraticMrfOptions& io, RtfSearchStats& st,
                     std::vector<QuadraticMrfSolution>& solved) const;

  RtfIndexOptions options_;                          // as built
  int dim_ = 0;                                      // descriptor dimension
  std::vector<std::string> names_;                   // per model: name
  std::vector<std::string> categories_;              // per model: category
  std::vector<Eigen::Vector3f> box_min_, box_size_;  // per model: bounding box of its keypoints
  std::vector<LinearSplitTree> unary_;               // the unary forest's trees (classes = model ids)
  std::vector<std::vector<LinearSplitTree>> voxel_;  // per model: its voxel forest's trees (classes = voxel ids)
  std::int64_t num_training_features_ = 0;           // features the unary forest was trained on
  std::vector<float> model_weights_;                 // per model: unary column weight (1, or F̄ / F_n balanced)
  std::vector<float> edge_scales_;                   // per model: factor turning matched-point distances into wⁿ_ij
  std::string metadata_;                             // application text
  PairwiseChance pairwise_chance_ = PairwiseChance::query;         // search-time: the edge weights' chance level
  PairwiseTerm pairwise_term_ = PairwiseTerm::distance_agreement;  // search-time: the pairwise term's form
  double agreement_weight_ = 4.0;  // search-time: κ of distance_agreement (chosen on split 1 of the benchmark)
  // Added features, dropped by build():
  std::vector<RowMatrixXf> pending_descriptors_;        // per model
  std::vector<Points3f> pending_positions_;             // per model
  std::vector<RowMatrixXf> pending_dense_descriptors_;  // per model: the extra (dense) features
  std::vector<Points3f> pending_dense_positions_;       // per model: their positions
};

}  // namespace mrf3d

#pragma once
// Forest: an ensemble of LinearSplitTrees (seed §2.4.2), each trained on a bootstrap sample or a subsample of the
// data, in parallel. A query's score vector is the mean of the leaf distributions its trees reach,
// μ(x) = (1/L) Σ_l p_l (seed eq. 2.6 and the testing phase after it). FAISS-like interface: train, search
// (top-k classes by mean probability), predict_proba (the dense mean), reset, save / load.
//
// Reproducible: the same data, options and rng state give the same forest (byte-identical files) for any thread
// count; tree t draws its rows and its seed from derive_rng(seed, t).
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "mrf3d/core/linear_split_tree.h"

namespace mrf3d {

using RowMatrixXi32 = Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;  // n × k ids

struct ForestOptions {
  int num_trees = 128;           // trees in the ensemble (>= 1)
  LinearSplitTreeOptions tree;   // options of every tree
  float sample_fraction = 1.0f;  // rows per tree = max(1, round(fraction · n)); (0, 1] without bootstrap
  bool bootstrap = true;         // true: draw rows with replacement; false: a subsample without replacement
};

class Forest {
 public:
  Forest() = default;  // empty; train() or load() fills it

  // Trains num_trees trees in parallel (replacing any previous content).
  // Inputs:
  //   X            n × d training samples (finite)
  //   labels       n class ids in [0, num_classes)
  //   num_classes  number of classes (>= 1)
  //   proposer     split candidates (shared by all trees; const, thread-safe)
  //   options      see ForestOptions
  //   rng          draws the forest's seed (one value)
  // Throws InputError("X" / "labels", position, problem) on bad data, mrf3d::Error on bad options.
  void train(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels, int num_classes,
             const SplitProposer& proposer, const ForestOptions& options, Rng& rng);

  // Top-k classes per query by mean leaf probability (descending, ties by class id); parallel over queries.
  // Inputs:
  //   X        n × dim() queries (NaN projections go left)
  //   k        classes per query (>= 1)
  // Outputs (resized to n × k):
  //   scores   mean probabilities, in [0, 1]
  //   classes  class ids; -1 (score 0) where fewer than k classes have a non-zero score
  // Throws InputError("queries", ...) on a dimension mismatch, mrf3d::Error on an empty forest or k < 1.
  void search(const Eigen::Ref<const RowMatrixXf>& X, int k, RowMatrixXf& scores, RowMatrixXi32& classes) const;

  // Dense mean leaf distribution per query: out (resized to n × num_classes()) row i = μ(X.row(i)).
  void predict_proba(const Eigen::Ref<const RowMatrixXf>& X, RowMatrixXf& out) const;

  // Most probable class per query (search with k = 1). out.size() must be X.rows().
  void predict_top1(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const;

  // Drops all trees (back to empty).
  void reset();

  // Files: format "mrf3d.forest" (util/binary_file.h): dim, num_classes, the trees. save throws mrf3d::Error on
  // an empty forest or a failed write; load throws InputError naming the file on anything malformed.
  void save(const std::filesystem::path& path) const;
  static Forest load(const std::filesystem::path& path);

  bool empty() const noexcept { return trees_.empty(); }
  int dim() const noexcept { return dim_; }
  int num_classes() const noexcept { return num_classes_; }
  int num_trees() const noexcept { return static_cast<int>(trees_.size()); }
  const LinearSplitTree& tree(int t) const { return trees_.at(static_cast<std::size_t>(t)); }

 private:
  void check_queries(const Eigen::Ref<const RowMatrixXf>& X) const;
  int dim_ = 0;                         // input dimension (0 = empty)
  int num_classes_ = 0;                 // number of classes
  std::vector<LinearSplitTree> trees_;  // the ensemble
};

}  // namespace mrf3d

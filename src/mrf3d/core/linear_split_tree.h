#pragma once
// LinearSplitTree: a decision tree whose split nodes test a hyperplane, sgn(wᵀx + b) (seed §2.4.2, §5.3.1), with
// pluggable split proposals (SplitProposer) and leaves holding sparse class distributions.
//
// Training (seed Algorithm 4 / eq. 5.21–5.24): recursively, a node asks the proposer for candidates (w, b),
// normalises each so ‖w‖ = 1 (b scaled alike, so the hyperplane is unchanged), and keeps the one maximising
//     J = H(Y) − |Y+|/|Y| H(Y+) − |Y−|/|Y| H(Y−) − γ · | mean_i (wᵀx_i + b) |
// with H the Shannon entropy in bits, Y+ = {i : wᵀx_i + b ≥ 0} (the right child), Y− the rest (left child).
// The seed writes the balance term as γ|Σ_i(wᵀx_i + b)|; a sum grows with the node size, so here it is the mean,
// in the units of x along the unit normal: γ = 0.5 then trades half a bit of information gain for a mean signed
// distance of one unit from the hyperplane (meaningful for inputs of unit scale, such as [0, 1] image patches).
// γ = 0 is plain information gain. Candidates are evaluated in bulk: the node's samples are gathered into one
// contiguous block and projected on the distinct directions by matrix products (Eigen GEMM, 16 directions per
// product; large nodes evaluate the blocks in parallel), then one label histogram pass per candidate.
//
// A node becomes a leaf at max_depth, below min_samples_split samples, when pure, or when no candidate leaves at
// least min_samples_leaf samples on each side with information gain > min_information_gain. A leaf stores the
// class frequencies of its training samples (seed eq. 2.6), sorted by probability (descending, ties by class).
//
// Storage is flat (FAISS style): split weights as one row-major matrix, biases, child codes, and the leaves as a
// CSR sparse distribution. Child code c ≥ 0 is split node c; c < 0 is leaf −1 − c. Splits are numbered in
// depth-first pre-order (root 0), so every child split has a larger index than its parent.
//
// Reproducible: the same data, options and seed give the same tree (byte-identical files) for any thread count:
// each node draws from its own stream derive_rng(node_seed, depth), where the children's node seeds are drawn from
// the parent's stream; subtrees of large nodes are built in parallel and flattened afterwards in pre-order.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

struct LinearSplitTreeOptions {
  int max_depth = 12;                 // a node at this depth becomes a leaf (root depth 0); 0–64
  int min_samples_split = 2;          // nodes with fewer samples become leaves (>= 2)
  int min_samples_leaf = 1;           // candidates leaving fewer samples on a side are rejected (>= 1)
  float gamma = 0.0f;                 // balance weight γ of eq. 5.24, on the mean projection (>= 0)
  float min_information_gain = 0.0f;  // a candidate must gain more than this [bits] to be used
  bool optimize_threshold = false;    // true: ignore the proposers' b and pick the best b per direction exactly
                                      // (sort + sweep of the projections; costs m log m per direction)
  int max_leaf_classes = 0;           // keep only this many most probable classes per leaf (0 = all); the kept
                                      // probabilities are not renormalised, so a truncated leaf sums to < 1
  int max_eval_samples = 0;           // evaluate candidates on a random subset of at most this many of a node's
                                      // samples (0 = all); partitioning always uses all samples
};

// One leaf's sparse distribution: parallel spans, sorted by probability descending.
struct LeafDistribution {
  std::span<const std::int32_t> classes;  // class ids
  std::span<const float> probabilities;   // frequency of each class among the leaf's training samples
};

class LinearSplitTree {
 public:
  LinearSplitTree() = default;  // empty; train() or load() fills it

  // Trains the tree (replacing any previous content).
  // Inputs:
  //   X            n × d training samples (finite)
  //   labels       n class ids in [0, num_classes)
  //   num_classes  number of classes (>= 1)
  //   proposer     split candidates per node (shared, const, thread-safe)
  //   options      see LinearSplitTreeOptions
  //   rng          draws the tree's seed (one value); nodes use derived streams
  //   rows         rows of X to train on, repeats allowed (bootstrap); empty = all rows
  // Throws InputError("X" / "labels" / "rows", position, problem) on bad data, mrf3d::Error on bad options or a
  // proposer returning a malformed candidate.
  void train(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels, int num_classes,
             const SplitProposer& proposer, const LinearSplitTreeOptions& options, Rng& rng,
             std::span<const std::int32_t> rows = {});

  // Leaf reached by one sample x (dim() floats). A NaN projection goes left (a non-finite value at a coordinate
  // that a sparse split's direction does not use does not reach its projection). Throws InputError if the size
  // differs.
  int leaf_index(std::span<const float> x) const;
  // Same without the size check (x must point at dim() floats).
  int leaf_index_unchecked(const float* x) const noexcept;

  // Serial batch routing without checks: out[i] = leaf_index_unchecked(X + i·stride) for i < rows. Rows go down
  // in interleaved groups, so one row's dependent node loads overlap the others' (a deep tree misses the cache).
  void leaf_indices_unchecked(const float* X, std::ptrdiff_t stride, std::size_t rows,
                              std::int32_t* out) const noexcept;

  // Sparse distribution of one leaf (0 <= leaf < num_leaves()).
  LeafDistribution leaf_distribution(int leaf) const;
  // A cache hint for a later leaf_distribution(leaf) (0 <= leaf < num_leaves(), unchecked): fetches its offsets.
  void prefetch_leaf(int leaf) const noexcept {
    __builtin_prefetch(leaf_offsets_.data() + static_cast<std::size_t>(leaf));
  }
  // A cache hint for routing a batch through the whole tree: streams its routing arrays and leaves into the cache
  // (one sequential pass, where routing alone would miss on every deep node). For small trees used many times per
  // query from cold memory, e.g. the RTF index's per-model voxel forests.
  void prefetch_all() const noexcept;

  // Batch routing: out[i] = leaf_index(X.row(i)); parallel over rows. out.size() must be X.rows().
  void leaf_indices(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const;

  // Batch classification: out[i] = most probable class of the leaf X.row(i) reaches; parallel over rows.
  void predict_top1(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const;

  // Files: format "mrf3d.linear_split_tree" (util/binary_file.h). save throws mrf3d::Error on an empty tree or a
  // failed write; load throws InputError naming the file on anything malformed.
  void save(const std::filesystem::path& path) const;
  static LinearSplitTree load(const std::filesystem::path& path);

  // How a payload lays out the split normals: kDenseSplitRows (tree files v1, forest v1, RTF index v2, EPLL
  // component index v1) writes every normal as dim() floats; kCompactSplitRows (the current files) writes a
  // count per split, then the coordinates and values of the sparse ones and the full rows of the dense ones —
  // a depth-14 retrieval forest's 8-of-128 rows take 1/7 of the space.
  enum class SplitRowLayout { kDenseSplitRows, kCompactSplitRows };
  // The layout of a container file of `version`, whose format went compact at `first_compact_version`.
  static constexpr SplitRowLayout split_row_layout(std::uint32_t version, std::uint32_t first_compact_version) {
    return version >= first_compact_version ? SplitRowLayout::kCompactSplitRows : SplitRowLayout::kDenseSplitRows;
  }

  // The payload alone, for containers holding several trees (Forest). write() uses kCompactSplitRows; read()
  // takes the layout the container's version implies and validates the whole structure; where prefixes error
  // positions (e.g. "tree 3").
  void write(BinaryWriter& out) const;
  static LinearSplitTree read(BinaryReader& in, const std::string& where = "",
                              SplitRowLayout layout = SplitRowLayout::kCompactSplitRows);

  bool empty() const noexcept { return dim_ == 0; }
  int dim() const noexcept { return dim_; }
  int num_classes() const noexcept { return num_classes_; }
  int num_splits() const noexcept { return static_cast<int>(biases_.size()); }
  int num_leaves() const noexcept { return static_cast<int>(leaf_sizes_.size()); }
  int depth() const noexcept { return depth_; }         // longest root-to-leaf path in splits (0 for a single leaf)
  std::int32_t root() const noexcept { return root_; }  // child code of the root (0, or −1 for a single leaf)
  // num_splits × dim split normals (unit rows), rebuilt from the compact routing copy: a copy, not a view.
  RowMatrixXf split_weights() const;
  std::span<const float> split_biases() const noexcept { return biases_; }
  std::span<const std::int32_t> left_children() const noexcept { return left_; }     // child codes (wᵀx + b < 0)
  std::span<const std::int32_t> right_children() const noexcept { return right_; }   // child codes (wᵀx + b ≥ 0)
  std::span<const std::int32_t> leaf_sizes() const noexcept { return leaf_sizes_; }  // training samples per leaf

 private:
  friend class Forest;
  // train() without validating X and labels (Forest validates once for all trees).
  void train_unchecked(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels, int num_classes,
                       const SplitProposer& proposer, const LinearSplitTreeOptions& options, std::uint64_t seed,
                       std::vector<std::int32_t> rows);

  int dim_ = 0;                             // input dimension d (0 = empty tree)
  int num_classes_ = 0;                     // number of classes
  int depth_ = 0;                           // longest root-to-leaf path
  std::int32_t root_ = -1;                  // child code of the root
  std::vector<float> biases_;               // split offsets b
  std::vector<std::int32_t> left_;          // child code taken when wᵀx + b < 0
  std::vector<std::int32_t> right_;         // child code taken when wᵀx + b ≥ 0
  std::vector<std::int32_t> leaf_offsets_;  // CSR: leaf l owns entries [offsets[l], offsets[l+1])
  std::vector<std::int32_t> leaf_classes_;  // CSR class ids
  std::vector<float> leaf_probs_;           // CSR probabilities
  std::vector<std::int32_t> leaf_sizes_;    // training samples that reached each leaf

  // The split normals, compactly (built by train() and read(), which never hold all dense rows at once): a split
  // whose direction has few non-zeros (the retrieval forests' 8 of 128) keeps only those, ordered by dot_fixed's
  // lane, so routing adds the same products in the same order — bit-identical projections — while touching 1/8 of
  // the memory; a dense direction keeps its row in dense_weights_. (A depth-14 retrieval forest held 1 GB of
  // mostly-zero dense rows before.)
  struct RouteEntry {
    std::uint32_t index : 28;  // coordinate (dim() < 2^24)
    std::uint32_t lane : 4;    // dot_fixed's accumulator of it: index mod 8, or 8 in the tail
    float weight;              // its non-zero weight
  };
  struct RouteNode {
    float bias;                // b
    std::int32_t left, right;  // child codes
    std::int32_t begin;        // first entry in route_entries_, or (count −1) its row of dense_weights_
    std::int32_t count;        // entries, or −1: dense
  };
  std::vector<RouteNode> route_;           // one per split node
  std::vector<RouteEntry> route_entries_;  // the sparse splits' non-zeros
  std::vector<float> dense_weights_;       // the dense splits' rows, dim() floats each
  // Appends split `c`'s routing node from its dense normal w (dim() floats); biases_, left_, right_ hold c already.
  void add_route_node(std::size_t c, const float* w, std::vector<RouteEntry>& scratch);
  // The same from a split's non-zeros as a file stores them (count coordinates in increasing order, their values),
  // without a dense row unless the direction is dense (dense_row: scratch for that case).
  void add_sparse_route_node(std::size_t c, const std::uint32_t* coordinates, const float* values, std::size_t count,
                             std::vector<RouteEntry>& scratch, std::vector<float>& dense_row);
  // Whether a split with this many non-zeros keeps a dense row (it would not pay as sparse entries, or they would
  // overflow the int32 offsets).
  bool stores_dense(std::size_t nonzeros) const noexcept;
  // The routing entry of coordinate j with its weight, in dot_fixed's lane of j.
  RouteEntry route_entry(std::uint32_t j, float weight) const noexcept;
  // Append split c's routing node: its dense row w (dim() floats), or its non-zeros nz in coordinate order.
  void append_dense_route_node(std::size_t c, const float* w);
  void append_sparse_route_node(std::size_t c, const std::vector<RouteEntry>& nz);
  void push_route_node(std::size_t c, const RouteNode& node);  // checks that c is the next split
  // Writes a split's dense normal (dim() floats) into row.
  void dense_split_row(const RouteNode& node, float* row) const;
  // Copies biases_, left_ and right_ into the routing nodes (read() knows the children only after the normals).
  void link_route_nodes();
  std::int32_t route_step(std::int32_t code, const float* x) const noexcept;  // child code after split `code`
};

// Validates training inputs shared by trees and forests: X finite with >= 1 column, labels.size() == X.rows(),
// labels in [0, num_classes), num_classes >= 1. Throws InputError("X" / "labels", "row i", problem).
void check_training_data(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels, int num_classes);

}  // namespace mrf3d

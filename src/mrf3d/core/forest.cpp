#include "mrf3d/core/forest.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"

namespace mrf3d {

namespace {
constexpr char kForestFormat[] = "mrf3d.forest";
constexpr std::uint32_t kForestVersion = 2;  // 2: trees with compact split rows (1 still read)
constexpr Eigen::Index kQueryBlock = 512;    // queries routed together through one tree (keeps its weights cached)

// Routes a block of queries through every tree; leaves is (queries × trees), row-major.
void route_block(const std::vector<LinearSplitTree>& trees, const Eigen::Ref<const RowMatrixXf>& X, Eigen::Index q0,
                 Eigen::Index q1, std::vector<std::int32_t>& leaves) {
  const std::size_t nt = trees.size();
  leaves.resize(static_cast<std::size_t>(q1 - q0) * nt);
  for (std::size_t t = 0; t < nt; ++t)
    for (Eigen::Index q = q0; q < q1; ++q)
      leaves[static_cast<std::size_t>(q - q0) * nt + t] = trees[t].leaf_index_unchecked(X.data() + q * X.outerStride());
}
}  // namespace

void Forest::train(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels, int num_classes,
                   const SplitProposer& proposer, const ForestOptions& options, Rng& rng) {
  if (options.num_trees < 1)
    throw Error("ForestOptions: num_trees must be >= 1, got " + std::to_string(options.num_trees));
  if (!(options.sample_fraction > 0.0f) || !std::isfinite(options.sample_fraction) ||
      (!options.bootstrap && options.sample_fraction > 1.0f))
    throw Error("ForestOptions: sample_fraction must be in (0, 1] (or > 0 with bootstrap), got " +
                std::to_string(options.sample_fraction));
  check_training_data(X, labels, num_classes);
  reset();
  const std::uint64_t seed = rng();
  const auto n = static_cast<std::int64_t>(X.rows());
  const auto per_tree = std::max<std::int64_t>(1, std::llround(static_cast<double>(options.sample_fraction) * n));
  if (per_tree > std::numeric_limits<std::int32_t>::max()) throw Error("ForestOptions: too many rows per tree");
  std::vector<LinearSplitTree> trees(static_cast<std::size_t>(options.num_trees));
  ProgressBar bar("forest", trees.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, options.num_trees, 1), [&](const tbb::blocked_range<int>& r) {
    for (int t = r.begin(); t < r.end(); ++t) {
      Rng tree_rng = derive_rng(seed, static_cast<std::uint64_t>(t));
      std::vector<std::int32_t> rows;
      if (options.bootstrap) {
        std::uniform_int_distribution<std::int32_t> pick(0, static_cast<std::int32_t>(n - 1));
        rows.resize(static_cast<std::size_t>(per_tree));
        for (auto& row : rows) row = pick(tree_rng);
      } else {
        rows.resize(static_cast<std::size_t>(n));
        std::iota(rows.begin(), rows.end(), 0);
        for (std::int64_t i = 0; i < per_tree; ++i) {
          std::uniform_int_distribution<std::int64_t> pick(i, n - 1);
          std::swap(rows[static_cast<std::size_t>(i)], rows[static_cast<std::size_t>(pick(tree_rng))]);
        }
        rows.resize(static_cast<std::size_t>(per_tree));
      }
      std::sort(rows.begin(), rows.end());  // memory locality; the order is part of the deterministic stream
      const std::uint64_t tree_seed = tree_rng();
      trees[static_cast<std::size_t>(t)].train_unchecked(X, labels, num_classes, proposer, options.tree, tree_seed,
                                                         std::move(rows));
      bar.advance();
    }
  });
  trees_ = std::move(trees);
  dim_ = static_cast<int>(X.cols());
  num_classes_ = num_classes;
}

void Forest::check_queries(const Eigen::Ref<const RowMatrixXf>& X) const {
  if (empty()) throw Error("Forest: the forest is empty (train or load it first)");
  if (X.cols() != dim_)
    throw InputError("queries", "",
                     "have " + std::to_string(X.cols()) + " columns, the forest expects " + std::to_string(dim_));
}

void Forest::search(const Eigen::Ref<const RowMatrixXf>& X, int k, RowMatrixXf& scores, RowMatrixXi32& classes) const {
  check_queries(X);
  if (k < 1) throw Error("Forest::search: k must be >= 1, got " + std::to_string(k));
  const Eigen::Index n = X.rows();
  scores.setZero(n, k);
  classes.setConstant(n, k, -1);
  const float inv_trees = 1.0f / static_cast<float>(trees_.size());
  const std::size_t nt = trees_.size();
  tbb::parallel_for(
      tbb::blocked_range<Eigen::Index>(0, n, kQueryBlock), [&](const tbb::blocked_range<Eigen::Index>& r) {
        std::vector<float> acc(static_cast<std::size_t>(num_classes_), 0.0f);
        std::vector<std::int32_t> touched, leaves;
        for (Eigen::Index q0 = r.begin(); q0 < r.end(); q0 += kQueryBlock) {
          const Eigen::Index q1 = std::min(r.end(), q0 + kQueryBlock);
          route_block(trees_, X, q0, q1, leaves);
          for (Eigen::Index q = q0; q < q1; ++q) {
            touched.clear();
            for (std::size_t t = 0; t < nt; ++t) {
              const LeafDistribution dist =
                  trees_[t].leaf_distribution(leaves[static_cast<std::size_t>(q - q0) * nt + t]);
              for (std::size_t e = 0; e < dist.classes.size(); ++e) {
                float& a = acc[static_cast<std::size_t>(dist.classes[e])];
                if (a == 0.0f) touched.push_back(dist.classes[e]);
                a += dist.probabilities[e];
              }
            }
            const std::size_t kk = std::min(touched.size(), static_cast<std::size_t>(k));
            std::partial_sort(touched.begin(), touched.begin() + static_cast<std::ptrdiff_t>(kk), touched.end(),
                              [&](std::int32_t a, std::int32_t b) {
                                const float sa = acc[static_cast<std::size_t>(a)],
                                            sb = acc[static_cast<std::size_t>(b)];
                                return sa != sb ? sa > sb : a < b;
                              });
            for (std::size_t j = 0; j < kk; ++j) {
              scores(q, static_cast<Eigen::Index>(j)) = acc[static_cast<std::size_t>(touched[j])] * inv_trees;
              classes(q, static_cast<Eigen::Index>(j)) = touched[j];
            }
            for (std::int32_t c : touched) acc[static_cast<std::size_t>(c)] = 0.0f;
          }
        }
      });
}

void Forest::predict_proba(const Eigen::Ref<const RowMatrixXf>& X, RowMatrixXf& out) const {
  check_queries(X);
  const Eigen::Index n = X.rows();
  out.setZero(n, num_classes_);
  const float inv_trees = 1.0f / static_cast<float>(trees_.size());
  const std::size_t nt = trees_.size();
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, kQueryBlock),
                    [&](const tbb::blocked_range<Eigen::Index>& r) {
                      std::vector<std::int32_t> leaves;
                      for (Eigen::Index q0 = r.begin(); q0 < r.end(); q0 += kQueryBlock) {
                        const Eigen::Index q1 = std::min(r.end(), q0 + kQueryBlock);
                        route_block(trees_, X, q0, q1, leaves);
                        for (Eigen::Index q = q0; q < q1; ++q) {
                          float* row = out.data() + q * num_classes_;
                          for (std::size_t t = 0; t < nt; ++t) {
                            const LeafDistribution dist =
                                trees_[t].leaf_distribution(leaves[static_cast<std::size_t>(q - q0) * nt + t]);
                            for (std::size_t e = 0; e < dist.classes.size(); ++e)
                              row[dist.classes[e]] += dist.probabilities[e];
                          }
                          for (int c = 0; c < num_classes_; ++c) row[c] *= inv_trees;
                        }
                      }
                    });
}

void Forest::predict_top1(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const {
  check_queries(X);
  if (out.size() != static_cast<std::size_t>(X.rows()))
    throw Error("Forest::predict_top1: output has " + std::to_string(out.size()) + " entries for " +
                std::to_string(X.rows()) + " queries");
  RowMatrixXf scores;
  RowMatrixXi32 classes;
  search(X, 1, scores, classes);
  for (Eigen::Index i = 0; i < X.rows(); ++i) out[static_cast<std::size_t>(i)] = classes(i, 0);
}

void Forest::reset() {
  trees_.clear();
  dim_ = 0;
  num_classes_ = 0;
}

void Forest::save(const std::filesystem::path& path) const {
  if (empty()) throw Error(path.string() + ": cannot save an empty forest");
  BinaryWriter out;
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(dim_));
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(num_classes_));
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(trees_.size()));
  for (const LinearSplitTree& t : trees_) t.write(out);
  write_binary_file(path, kForestFormat, kForestVersion, out);
}

Forest Forest::load(const std::filesystem::path& path) {
  std::uint32_t version = 0;
  BinaryReader in = read_binary_file(path, kForestFormat, 1, kForestVersion, version);
  const auto layout = LinearSplitTree::split_row_layout(version, 2);
  const auto dim = in.read_pod<std::uint32_t>();
  const auto num_classes = in.read_pod<std::uint32_t>();
  const auto num_trees = in.read_pod<std::uint32_t>();
  if (num_trees == 0) in.fail("header", "the forest has no trees");
  Forest f;
  for (std::uint32_t t = 0; t < num_trees; ++t) {
    const std::string where = "tree " + std::to_string(t);
    LinearSplitTree tree = LinearSplitTree::read(in, where, layout);
    if (static_cast<std::uint32_t>(tree.dim()) != dim || static_cast<std::uint32_t>(tree.num_classes()) != num_classes)
      in.fail(where, "dimension / class count differ from the forest's (" + std::to_string(dim) + ", " +
                         std::to_string(num_classes) + ")");
    f.trees_.push_back(std::move(tree));
  }
  in.expect_end();
  f.dim_ = static_cast<int>(dim);
  f.num_classes_ = static_cast<int>(num_classes);
  return f;
}

}  // namespace mrf3d

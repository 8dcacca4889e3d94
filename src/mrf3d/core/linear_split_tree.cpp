#include "mrf3d/core/linear_split_tree.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr char kTreeFormat[] = "mrf3d.linear_split_tree";
constexpr std::uint32_t kTreeVersion = 2;  // 2: compact split rows (1 still read)
constexpr int kMaxDepth = 64;
constexpr int kColumnBlock = 16;                       // directions projected per GEMM block
constexpr double kParallelEvalWork = double(1 << 22);  // m·d·directions above which a node evaluates in parallel
constexpr std::size_t kParallelChildren = 4096;        // nodes with more samples build their children in parallel

// Dot product with a fixed summation order (8 lanes, then a fixed tree), so training-time partitioning and
// queries agree bit for bit whatever the pointers' alignment.
inline float dot_fixed(const float* a, const float* b, int d) noexcept {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int j = 0;
  for (; j + 8 <= d; j += 8)
    for (int k = 0; k < 8; ++k) acc[k] += a[j + k] * b[j + k];
  float tail = 0.0f;
  for (; j < d; ++j) tail += a[j] * b[j];
  return (((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))) + tail;
}

// right if `go_right`, else left, without a branch: the side is a coin flip at most nodes, and a mispredicted
// branch per level (≈ 15 cycles) stalled the descent and kept several descents from overlapping.
inline std::int32_t pick_child(bool go_right, std::int32_t left, std::int32_t right) noexcept {
  const std::int32_t mask = -static_cast<std::int32_t>(go_right);
  return (right & mask) | (left & ~mask);
}

std::string at_position(const std::string& where, const std::string& what) {
  return where.empty() ? what : where + ", " + what;
}

void check_options(const LinearSplitTreeOptions& o) {
  auto bad = [](const std::string& what) { throw Error("LinearSplitTreeOptions: " + what); };
  if (o.max_depth < 0 || o.max_depth > kMaxDepth)
    bad("max_depth must be in [0, 64], got " + std::to_string(o.max_depth));
  if (o.min_samples_split < 2) bad("min_samples_split must be >= 2, got " + std::to_string(o.min_samples_split));
  if (o.min_samples_leaf < 1) bad("min_samples_leaf must be >= 1, got " + std::to_string(o.min_samples_leaf));
  if (!(o.gamma >= 0.0f) || !std::isfinite(o.gamma)) bad("gamma must be finite and >= 0");
  if (!std::isfinite(o.min_information_gain)) bad("min_information_gain must be finite");
  if (o.max_leaf_classes < 0) bad("max_leaf_classes must be >= 0");
  if (o.max_eval_samples < 0 || o.max_eval_samples == 1) bad("max_eval_samples must be 0 or >= 2");
}

// A node of the tree under construction (flattened afterwards in pre-order).
struct BuildNode {
  bool leaf = true;                        // leaf or split
  Eigen::VectorXf w;                       // split: unit normal
  float b = 0.0f;                          // split: offset
  std::unique_ptr<BuildNode> left, right;  // split: children
  std::vector<std::int32_t> classes;       // leaf: class ids, most probable first
  std::vector<float> probs;                // leaf: probabilities
  std::int32_t size = 0;                   // leaf: training samples
};

struct Split {
  bool found = false;  // a valid candidate exists
  Eigen::VectorXf w;   // unit normal
  float b = 0.0f;      // offset
};

// Per-candidate evaluation result.
struct Score {
  double objective = -std::numeric_limits<double>::infinity();  // eq. 5.24
  float b = 0.0f;                                               // normalised offset
  bool valid = false;                                           // both sides big enough, gain above the minimum
};

struct Builder {
  const Eigen::Ref<const RowMatrixXf>& X;  // training data
  std::span<const std::int32_t> labels;    // training labels (per row of X)
  int num_classes;                         // number of classes
  const SplitProposer& proposer;           // candidate generator
  const LinearSplitTreeOptions& opt;       // options
  std::vector<double> xlogx;               // xlogx[c] = c·log2(c)

  const float* row(std::int32_t r) const { return X.data() + static_cast<std::ptrdiff_t>(r) * X.outerStride(); }

  std::unique_ptr<BuildNode> make_leaf(std::span<const std::int32_t> hist, std::size_t m) const {
    auto node = std::make_unique<BuildNode>();
    std::vector<std::pair<std::int32_t, std::int32_t>> entries;  // (count, class)
    for (int c = 0; c < num_classes; ++c)
      if (hist[static_cast<std::size_t>(c)] > 0) entries.emplace_back(hist[static_cast<std::size_t>(c)], c);
    std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    if (opt.max_leaf_classes > 0 && entries.size() > static_cast<std::size_t>(opt.max_leaf_classes))
      entries.resize(static_cast<std::size_t>(opt.max_leaf_classes));
    node->classes.reserve(entries.size());
    node->probs.reserve(entries.size());
    for (const auto& [count, c] : entries) {
      node->classes.push_back(c);
      node->probs.push_back(static_cast<float>(static_cast<double>(count) / static_cast<double>(m)));
    }
    node->size = static_cast<std::int32_t>(m);
    return node;
  }

  // Scores the candidates of one block of directions.
  void evaluate_block(const RowMatrixXf& xn, std::span<const std::int32_t> ln, std::span<const std::int32_t> hn,
                      std::span<const std::int32_t> present, double s_total, const Eigen::MatrixXf& wt, int u0, int u1,
                      std::span<const int> col_begin, std::span<const float> bn, std::span<Score> scores) const {
    const auto m = static_cast<std::int32_t>(xn.rows());
    const Eigen::MatrixXf proj = xn * wt.middleCols(u0, u1 - u0);  // m × block, one column per direction
    std::vector<std::int32_t> hp(static_cast<std::size_t>(num_classes), 0);
    std::vector<std::int32_t> order;
    const double n_term = xlogx[static_cast<std::size_t>(m)] - s_total;  // m·H(Y)
    const double inv_m = 1.0 / m;
    auto gain_of = [&](std::int32_t npos, double s_pos, double s_neg) {
      const std::int32_t nneg = m - npos;
      return (n_term - (xlogx[static_cast<std::size_t>(npos)] - s_pos) -
              (xlogx[static_cast<std::size_t>(nneg)] - s_neg)) *
             inv_m;
    };
    for (int u = u0; u < u1; ++u) {
      const float* p = proj.col(u - u0).data();
      double sum = 0.0;
      for (std::int32_t i = 0; i < m; ++i) sum += p[i];
      const double mean_p = sum * inv_m;
      if (!opt.optimize_threshold) {
        for (int c = col_begin[static_cast<std::size_t>(u)]; c < col_begin[static_cast<std::size_t>(u) + 1]; ++c) {
          const float b = bn[static_cast<std::size_t>(c)];
          std::int32_t npos = 0;
          for (std::int32_t i = 0; i < m; ++i) {
            const std::int32_t s = (p[i] + b >= 0.0f) ? 1 : 0;
            hp[static_cast<std::size_t>(ln[static_cast<std::size_t>(i)])] += s;
            npos += s;
          }
          double s_pos = 0.0, s_neg = 0.0;
          for (std::int32_t k : present) {
            const auto kk = static_cast<std::size_t>(k);
            s_pos += xlogx[static_cast<std::size_t>(hp[kk])];
            s_neg += xlogx[static_cast<std::size_t>(hn[kk] - hp[kk])];
            hp[kk] = 0;
          }
          Score& sc = scores[static_cast<std::size_t>(c)];
          if (npos < opt.min_samples_leaf || m - npos < opt.min_samples_leaf) continue;
          const double gain = gain_of(npos, s_pos, s_neg);
          if (!(gain > opt.min_information_gain)) continue;
          sc.objective = gain - opt.gamma * std::fabs(mean_p + b);
          sc.b = b;
          sc.valid = true;
        }
      } else {
        // Exact threshold: sort the projections and sweep, moving one sample at a time from right to left.
        order.resize(static_cast<std::size_t>(m));
        std::iota(order.begin(), order.end(), 0);
        std::sort(order.begin(), order.end(),
                  [p](std::int32_t a, std::int32_t b) { return p[a] < p[b] || (p[a] == p[b] && a < b); });
        double s_left = 0.0, s_right = s_total;
        Score best;
        for (std::int32_t k = 0; k + 1 < m; ++k) {
          const std::int32_t i = order[static_cast<std::size_t>(k)];
          const auto c = static_cast<std::size_t>(ln[static_cast<std::size_t>(i)]);
          const std::int32_t left_before = hp[c], right_before = hn[c] - hp[c];
          s_left += xlogx[static_cast<std::size_t>(left_before + 1)] - xlogx[static_cast<std::size_t>(left_before)];
          s_right += xlogx[static_cast<std::size_t>(right_before - 1)] - xlogx[static_cast<std::size_t>(right_before)];
          hp[c] = left_before + 1;
          const float lo = p[i], hi = p[order[static_cast<std::size_t>(k) + 1]];
          if (!(lo < hi)) continue;
          const std::int32_t nleft = k + 1, npos = m - nleft;
          if (nleft < opt.min_samples_leaf || npos < opt.min_samples_leaf) continue;
          const double gain = gain_of(npos, s_right, s_left);
          if (!(gain > opt.min_information_gain)) continue;
          float t = 0.5f * (lo + hi);
          if (!(t > lo)) t = hi;
          const double objective = gain - opt.gamma * std::fabs(mean_p - t);
          if (objective > best.objective) best = {objective, -t, true};
        }
        for (std::int32_t k : present) hp[static_cast<std::size_t>(k)] = 0;
        scores[static_cast<std::size_t>(col_begin[static_cast<std::size_t>(u)])] = best;
      }
    }
  }

  // Proposes, evaluates and picks the best split of a node; all scratch is freed on return.
  Split choose_split(const std::int32_t* rows, std::size_t m, int depth, Rng& rng) const {
    const int d = static_cast<int>(X.cols());
    // The samples to evaluate on: all, or a random subset (sorted, for locality).
    std::vector<std::int32_t> subset;
    const std::int32_t* er = rows;
    std::size_t em = m;
    if (opt.max_eval_samples > 0 && m > static_cast<std::size_t>(opt.max_eval_samples)) {
      subset.assign(rows, rows + m);
      em = static_cast<std::size_t>(opt.max_eval_samples);
      for (std::size_t i = 0; i < em; ++i) {
        std::uniform_int_distribution<std::size_t> pick(i, m - 1);
        std::swap(subset[i], subset[pick(rng)]);
      }
      subset.resize(em);
      std::sort(subset.begin(), subset.end());
      er = subset.data();
    }
    RowMatrixXf xn(static_cast<Eigen::Index>(em), d);
    std::vector<std::int32_t> ln(em);
    std::vector<std::int32_t> hn(static_cast<std::size_t>(num_classes), 0);
    for (std::size_t i = 0; i < em; ++i) {
      std::memcpy(xn.data() + static_cast<std::ptrdiff_t>(i) * d, row(er[i]),
                  sizeof(float) * static_cast<std::size_t>(d));
      ln[i] = labels[static_cast<std::size_t>(er[i])];
      ++hn[static_cast<std::size_t>(ln[i])];
    }

    std::vector<SplitCandidate> cands;
    proposer.propose(NodeSamples{xn, ln, hn, depth}, rng, cands);
    if (cands.empty()) return {};

    // Normalise; consecutive identical directions share one projection column.
    const int nc = static_cast<int>(cands.size());
    Eigen::MatrixXf wt(d, nc);
    std::vector<int> col_begin;
    std::vector<float> bn(static_cast<std::size_t>(nc));
    float norm = 1.0f;
    for (int c = 0; c < nc; ++c) {
      const SplitCandidate& cand = cands[static_cast<std::size_t>(c)];
      if (cand.w.size() != d)
        throw Error("split proposer: candidate " + std::to_string(c) + " has " + std::to_string(cand.w.size()) +
                    " weights, the data has " + std::to_string(d) + " dimensions");
      const bool same = c > 0 && (cand.w.array() == cands[static_cast<std::size_t>(c) - 1].w.array()).all();
      if (!same) {
        norm = cand.w.norm();
        if (!(norm > 0.0f) || !std::isfinite(norm))
          throw Error("split proposer: candidate " + std::to_string(c) + " has a zero or non-finite direction");
        wt.col(static_cast<Eigen::Index>(col_begin.size())) = cand.w / norm;
        col_begin.push_back(c);
      }
      if (!std::isfinite(cand.b))
        throw Error("split proposer: candidate " + std::to_string(c) + " has a non-finite offset");
      bn[static_cast<std::size_t>(c)] = cand.b / norm;
    }
    const int nu = static_cast<int>(col_begin.size());
    col_begin.push_back(nc);

    std::vector<std::int32_t> present;
    double s_total = 0.0;
    for (int k = 0; k < num_classes; ++k)
      if (hn[static_cast<std::size_t>(k)] > 0) {
        present.push_back(k);
        s_total += xlogx[static_cast<std::size_t>(hn[static_cast<std::size_t>(k)])];
      }

    std::vector<Score> scores(static_cast<std::size_t>(nc));
    const int nblocks = (nu + kColumnBlock - 1) / kColumnBlock;
    auto run_block = [&](int blk) {
      const int u0 = blk * kColumnBlock, u1 = std::min(nu, u0 + kColumnBlock);
      evaluate_block(xn, ln, hn, present, s_total, wt, u0, u1, col_begin, bn, scores);
    };
    if (static_cast<double>(em) * d * nu >= kParallelEvalWork && nblocks > 1) {
      tbb::parallel_for(tbb::blocked_range<int>(0, nblocks, 1), [&](const tbb::blocked_range<int>& r) {
        for (int blk = r.begin(); blk < r.end(); ++blk) run_block(blk);
      });
    } else {
      for (int blk = 0; blk < nblocks; ++blk) run_block(blk);
    }

    // First best candidate wins (deterministic).
    int best = -1;
    for (int c = 0; c < nc; ++c)
      if (scores[static_cast<std::size_t>(c)].valid &&
          (best < 0 ||
           scores[static_cast<std::size_t>(c)].objective > scores[static_cast<std::size_t>(best)].objective))
        best = c;
    if (best < 0) return {};
    const int col =
        static_cast<int>(std::upper_bound(col_begin.begin(), col_begin.end(), best) - col_begin.begin()) - 1;
    Split split;
    split.found = true;
    split.w = wt.col(col);
    split.b = scores[static_cast<std::size_t>(best)].b;
    return split;
  }

  std::unique_ptr<BuildNode> build(std::int32_t* rows, std::size_t m, int depth, std::uint64_t seed) const {
    std::vector<std::int32_t> hist(static_cast<std::size_t>(num_classes), 0);
    for (std::size_t i = 0; i < m; ++i) ++hist[static_cast<std::size_t>(labels[static_cast<std::size_t>(rows[i])])];
    const auto present = std::count_if(hist.begin(), hist.end(), [](std::int32_t c) { return c > 0; });
    if (depth >= opt.max_depth || m < static_cast<std::size_t>(opt.min_samples_split) || present <= 1)
      return make_leaf(hist, m);

    Rng rng = derive_rng(seed, static_cast<std::uint64_t>(depth));
    Split split = choose_split(rows, m, depth, rng);
    if (!split.found) return make_leaf(hist, m);

    // Partition exactly as queries will route: right (wᵀx + b ≥ 0) after left, order kept.
    const int d = static_cast<int>(X.cols());
    std::vector<std::uint8_t> side(m);
    auto route = [&](std::size_t i0, std::size_t i1) {
      for (std::size_t i = i0; i < i1; ++i) side[i] = dot_fixed(split.w.data(), row(rows[i]), d) + split.b >= 0.0f;
    };
    if (m * static_cast<std::size_t>(d) >= (1u << 20)) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 4096),
                        [&](const tbb::blocked_range<std::size_t>& r) { route(r.begin(), r.end()); });
    } else {
      route(0, m);
    }
    std::vector<std::int32_t> tmp(m);
    std::size_t nleft = 0;
    for (std::size_t i = 0; i < m; ++i)
      if (!side[i]) tmp[nleft++] = rows[i];
    std::size_t k = nleft;
    for (std::size_t i = 0; i < m; ++i)
      if (side[i]) tmp[k++] = rows[i];
    if (nleft == 0 || nleft == m) return make_leaf(hist, m);
    std::copy(tmp.begin(), tmp.end(), rows);
    tmp = {};
    side = {};

    auto node = std::make_unique<BuildNode>();
    node->leaf = false;
    node->w = std::move(split.w);
    node->b = split.b;
    const std::uint64_t seed_left = rng(), seed_right = rng();
    auto build_left = [&] { node->left = build(rows, nleft, depth + 1, seed_left); };
    auto build_right = [&] { node->right = build(rows + nleft, m - nleft, depth + 1, seed_right); };
    if (m >= kParallelChildren) {
      tbb::parallel_invoke(build_left, build_right);
    } else {
      build_left();
      build_right();
    }
    return node;
  }
};

}  // namespace

void check_training_data(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels,
                         int num_classes) {
  if (X.rows() == 0) throw InputError("X", "", "no training samples");
  if (X.cols() == 0) throw InputError("X", "", "samples have no dimensions");
  if (X.cols() > std::numeric_limits<std::int32_t>::max() / 2 || X.rows() > std::numeric_limits<std::int32_t>::max())
    throw InputError("X", "", "too large (" + std::to_string(X.rows()) + " × " + std::to_string(X.cols()) + ")");
  if (num_classes < 1) throw InputError("num_classes", "", "must be >= 1, got " + std::to_string(num_classes));
  if (labels.size() != static_cast<std::size_t>(X.rows()))
    throw InputError("labels", "",
                     std::to_string(labels.size()) + " labels for " + std::to_string(X.rows()) + " samples");
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] < 0 || labels[i] >= num_classes)
      throw InputError("labels", "row " + std::to_string(i),
                       "label " + std::to_string(labels[i]) + " outside [0, " + std::to_string(num_classes) + ")");
  for (Eigen::Index r = 0; r < X.rows(); ++r)
    if (!X.row(r).allFinite()) throw InputError("X", "row " + std::to_string(r), "non-finite value");
}

void LinearSplitTree::train(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels,
                            int num_classes, const SplitProposer& proposer, const LinearSplitTreeOptions& options,
                            Rng& rng, std::span<const std::int32_t> rows) {
  check_options(options);
  check_training_data(X, labels, num_classes);
  std::vector<std::int32_t> r;
  if (rows.empty()) {
    r.resize(static_cast<std::size_t>(X.rows()));
    std::iota(r.begin(), r.end(), 0);
  } else {
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (rows[i] < 0 || rows[i] >= X.rows())
        throw InputError("rows", "entry " + std::to_string(i),
                         "row " + std::to_string(rows[i]) + " outside [0, " + std::to_string(X.rows()) + ")");
    r.assign(rows.begin(), rows.end());
  }
  const std::uint64_t seed = rng();
  train_unchecked(X, labels, num_classes, proposer, options, seed, std::move(r));
}

void LinearSplitTree::train_unchecked(const Eigen::Ref<const RowMatrixXf>& X, std::span<const std::int32_t> labels,
                                      int num_classes, const SplitProposer& proposer,
                                      const LinearSplitTreeOptions& options, std::uint64_t seed,
                                      std::vector<std::int32_t> rows) {
  check_options(options);
  *this = LinearSplitTree();
  const std::size_t n = rows.size();
  Builder builder{X, labels, num_classes, proposer, options, std::vector<double>(n + 1, 0.0)};
  for (std::size_t c = 1; c <= n; ++c) builder.xlogx[c] = static_cast<double>(c) * std::log2(static_cast<double>(c));
  std::unique_ptr<BuildNode> root = builder.build(rows.data(), n, 0, seed);
  rows = {};
  builder.xlogx = {};

  // Flatten in depth-first pre-order.
  const int d = static_cast<int>(X.cols());
  std::vector<float> weights;
  leaf_offsets_.push_back(0);
  auto flatten = [&](auto&& self, const BuildNode& node, int depth) -> std::int32_t {
    if (node.leaf) {
      const auto id = static_cast<std::int32_t>(leaf_sizes_.size());
      leaf_classes_.insert(leaf_classes_.end(), node.classes.begin(), node.classes.end());
      leaf_probs_.insert(leaf_probs_.end(), node.probs.begin(), node.probs.end());
      leaf_offsets_.push_back(static_cast<std::int32_t>(leaf_classes_.size()));
      leaf_sizes_.push_back(node.size);
      depth_ = std::max(depth_, depth);
      return -1 - id;
    }
    const auto id = static_cast<std::int32_t>(biases_.size());
    weights.insert(weights.end(), node.w.data(), node.w.data() + d);
    biases_.push_back(node.b);
    left_.push_back(0);
    right_.push_back(0);
    const std::int32_t l = self(self, *node.left, depth + 1);
    const std::int32_t r = self(self, *node.right, depth + 1);
    left_[static_cast<std::size_t>(id)] = l;
    right_[static_cast<std::size_t>(id)] = r;
    return id;
  };
  root_ = flatten(flatten, *root, 0);
  dim_ = d;
  num_classes_ = num_classes;
  route_.clear();
  route_entries_.clear();
  dense_weights_.clear();
  std::vector<RouteEntry> scratch;
  for (std::size_t c = 0; c < biases_.size(); ++c)
    add_route_node(c, weights.data() + c * static_cast<std::size_t>(d), scratch);
  link_route_nodes();
}

bool LinearSplitTree::stores_dense(std::size_t nonzeros) const noexcept {
  // Sparse only where it pays (and stays in int32 offsets); dense directions keep the plain dot product.
  return nonzeros * 4 > static_cast<std::size_t>(dim_) ||
         route_entries_.size() + nonzeros > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());
}

LinearSplitTree::RouteEntry LinearSplitTree::route_entry(std::uint32_t j, float weight) const noexcept {
  const auto d8 = static_cast<std::uint32_t>(dim_ / 8 * 8);
  return {j, j < d8 ? j % 8 : 8u, weight};  // lane: dot_fixed's accumulator of coordinate j (8: its tail)
}

void LinearSplitTree::add_route_node(std::size_t c, const float* w, std::vector<RouteEntry>& nz) {
  nz.clear();
  for (std::size_t j = 0; j < static_cast<std::size_t>(dim_); ++j)
    if (w[j] != 0.0f) nz.push_back(route_entry(static_cast<std::uint32_t>(j), w[j]));
  if (stores_dense(nz.size()))
    append_dense_route_node(c, w);
  else
    append_sparse_route_node(c, nz);
}

void LinearSplitTree::add_sparse_route_node(std::size_t c, const std::uint32_t* coordinates, const float* values,
                                            std::size_t count, std::vector<RouteEntry>& nz,
                                            std::vector<float>& dense_row) {
  nz.clear();
  for (std::size_t k = 0; k < count; ++k)
    if (values[k] != 0.0f) nz.push_back(route_entry(coordinates[k], values[k]));
  if (!stores_dense(nz.size())) {
    append_sparse_route_node(c, nz);
    return;
  }
  dense_row.assign(static_cast<std::size_t>(dim_), 0.0f);  // a dense direction keeps its full row
  for (std::size_t k = 0; k < count; ++k) dense_row[coordinates[k]] = values[k];
  append_dense_route_node(c, dense_row.data());
}

void LinearSplitTree::append_dense_route_node(std::size_t c, const float* w) {
  const std::size_t d = static_cast<std::size_t>(dim_);
  RouteNode node{0.0f, 0, 0, static_cast<std::int32_t>(dense_weights_.size() / d), -1};  // children: link_route_nodes()
  dense_weights_.insert(dense_weights_.end(), w, w + d);
  push_route_node(c, node);
}

void LinearSplitTree::append_sparse_route_node(std::size_t c, const std::vector<RouteEntry>& nz) {
  // Lane by lane, each in increasing coordinate order: dot_fixed's summation order with the zero products left
  // out (adding ±0 to an accumulator that starts at +0 changes no bit). nz is in coordinate order, so a counting
  // placement by lane is the stable sort by lane (std::stable_sort's buffer allocation per split took a large
  // share of loading a retrieval index).
  std::array<std::size_t, 10> start{};  // entries of lanes below l: start[l] (then the next free slot of lane l)
  for (const RouteEntry& e : nz) ++start[e.lane + 1];
  for (std::size_t l = 0; l + 1 < start.size(); ++l) start[l + 1] += start[l];
  const std::size_t begin = route_entries_.size();
  route_entries_.resize(begin + nz.size());
  for (const RouteEntry& e : nz) route_entries_[begin + start[e.lane]++] = e;
  push_route_node(c, {0.0f, 0, 0, static_cast<std::int32_t>(begin), static_cast<std::int32_t>(nz.size())});
}

void LinearSplitTree::push_route_node(std::size_t c, const RouteNode& node) {
  if (route_.size() != c) throw Error("LinearSplitTree: split nodes out of order");  // internal invariant
  route_.push_back(node);
}

void LinearSplitTree::link_route_nodes() {
  for (std::size_t c = 0; c < route_.size(); ++c) {
    route_[c].bias = biases_[c];
    route_[c].left = left_[c];
    route_[c].right = right_[c];
  }
}

void LinearSplitTree::dense_split_row(const RouteNode& node, float* row) const {
  const std::size_t d = static_cast<std::size_t>(dim_);
  if (node.count < 0) {
    std::copy_n(dense_weights_.data() + static_cast<std::size_t>(node.begin) * d, d, row);
    return;
  }
  std::fill_n(row, d, 0.0f);
  for (std::int32_t k = 0; k < node.count; ++k) {
    const RouteEntry& e = route_entries_[static_cast<std::size_t>(node.begin + k)];
    row[e.index] = e.weight;
  }
}

RowMatrixXf LinearSplitTree::split_weights() const {
  RowMatrixXf w(static_cast<Eigen::Index>(route_.size()), static_cast<Eigen::Index>(dim_));
  for (std::size_t c = 0; c < route_.size(); ++c)
    dense_split_row(route_[c], w.data() + c * static_cast<std::size_t>(dim_));
  return w;
}

inline std::int32_t LinearSplitTree::route_step(std::int32_t code, const float* x) const noexcept {
  const RouteNode& node = route_[static_cast<std::size_t>(code)];
  float s;
  if (node.count >= 0) {
    float acc[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};  // dot_fixed's 8 lanes and its tail
    for (const RouteEntry *e = route_entries_.data() + node.begin, *end = e + node.count; e != end; ++e)
      acc[e->lane] += e->weight * x[e->index];
    s = ((((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))) + acc[8]) + node.bias;
  } else {
    s = dot_fixed(dense_weights_.data() + static_cast<std::size_t>(node.begin) * static_cast<std::size_t>(dim_), x,
                  dim_) +
        node.bias;
  }
  return pick_child(s >= 0.0f, node.left, node.right);  // branch-free: the side is a coin flip
}

int LinearSplitTree::leaf_index_unchecked(const float* x) const noexcept {
  std::int32_t code = root_;
  while (code >= 0) code = route_step(code, x);
  return -1 - code;
}

void LinearSplitTree::leaf_indices_unchecked(const float* X, std::ptrdiff_t stride, std::size_t rows,
                                             std::int32_t* out) const noexcept {
  // 16 rows descend together, level by level: their dot products and node loads are independent, so they overlap
  // instead of each waiting on its own chain (with the branch-free child choice of route_step). 16 rather than 8:
  // the retrieval unary search 10.9 -> 9.7 ms per query (issue 4 benchmark, 2 threads); 32 measured the same as 16.
  constexpr std::size_t kGroup = 16;
  for (std::size_t g = 0; g < rows; g += kGroup) {
    const std::size_t n = std::min(kGroup, rows - g);
    std::int32_t code[kGroup];
    for (std::size_t k = 0; k < n; ++k) code[k] = root_;
    for (bool active = root_ >= 0; active;) {
      active = false;
      for (std::size_t k = 0; k < n; ++k)
        if (code[k] >= 0) {
          const RouteNode& node = route_[static_cast<std::size_t>(code[k])];
          if (node.count > 0) __builtin_prefetch(route_entries_.data() + node.begin);
        }
      for (std::size_t k = 0; k < n; ++k)
        if (code[k] >= 0) {
          code[k] = route_step(code[k], X + static_cast<std::ptrdiff_t>(g + k) * stride);
          if (code[k] >= 0) __builtin_prefetch(&route_[static_cast<std::size_t>(code[k])]);
          active = active || code[k] >= 0;
        }
    }
    for (std::size_t k = 0; k < n; ++k) out[g + k] = -1 - code[k];
  }
}

int LinearSplitTree::leaf_index(std::span<const float> x) const {
  if (empty()) throw Error("LinearSplitTree: the tree is empty (train or load it first)");
  if (x.size() != static_cast<std::size_t>(dim_))
    throw InputError("query", "",
                     "has " + std::to_string(x.size()) + " values, the tree expects " + std::to_string(dim_));
  return leaf_index_unchecked(x.data());
}

namespace {
template <class T>
void prefetch_array(const std::vector<T>& v) noexcept {
  const char* p = reinterpret_cast<const char*>(v.data());
  const std::size_t bytes = v.size() * sizeof(T);
  for (std::size_t b = 0; b < bytes; b += 64) __builtin_prefetch(p + b);
}
}  // namespace

void LinearSplitTree::prefetch_all() const noexcept {
  prefetch_array(route_);
  prefetch_array(route_entries_);
  prefetch_array(dense_weights_);
  prefetch_array(leaf_offsets_);
  prefetch_array(leaf_classes_);
  prefetch_array(leaf_probs_);
}

LeafDistribution LinearSplitTree::leaf_distribution(int leaf) const {
  if (leaf < 0 || leaf >= num_leaves())
    throw Error("LinearSplitTree: leaf " + std::to_string(leaf) + " outside [0, " + std::to_string(num_leaves()) + ")");
  const auto b = static_cast<std::size_t>(leaf_offsets_[static_cast<std::size_t>(leaf)]);
  const auto e = static_cast<std::size_t>(leaf_offsets_[static_cast<std::size_t>(leaf) + 1]);
  return {std::span<const std::int32_t>(leaf_classes_).subspan(b, e - b),
          std::span<const float>(leaf_probs_).subspan(b, e - b)};
}

namespace {
void check_batch(const LinearSplitTree& t, const Eigen::Ref<const RowMatrixXf>& X, std::size_t out_size) {
  if (t.empty()) throw Error("LinearSplitTree: the tree is empty (train or load it first)");
  if (X.cols() != t.dim())
    throw InputError("queries", "",
                     "have " + std::to_string(X.cols()) + " columns, the tree expects " + std::to_string(t.dim()));
  if (out_size != static_cast<std::size_t>(X.rows()))
    throw Error("LinearSplitTree: output has " + std::to_string(out_size) + " entries for " + std::to_string(X.rows()) +
                " queries");
}
}  // namespace

void LinearSplitTree::leaf_indices(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const {
  check_batch(*this, X, out.size());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, X.rows(), 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    leaf_indices_unchecked(X.data() + r.begin() * X.outerStride(), X.outerStride(),
                           static_cast<std::size_t>(r.end() - r.begin()), out.data() + r.begin());
  });
}

void LinearSplitTree::predict_top1(const Eigen::Ref<const RowMatrixXf>& X, std::span<std::int32_t> out) const {
  check_batch(*this, X, out.size());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, X.rows(), 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      const int leaf = leaf_index_unchecked(X.data() + i * X.outerStride());
      out[static_cast<std::size_t>(i)] =
          leaf_classes_[static_cast<std::size_t>(leaf_offsets_[static_cast<std::size_t>(leaf)])];
    }
  });
}

void LinearSplitTree::write(BinaryWriter& out) const {
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(dim_));
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(num_classes_));
  out.write_pod<std::int32_t>(root_);
  out.write_vector<float>(biases_);
  {  // Compact split rows: a count per split (dim() = a full row), the sparse rows' coordinates, every row's values.
    const std::size_t d = static_cast<std::size_t>(dim_);
    std::vector<std::uint32_t> counts, coordinates;
    std::vector<float> values, row(d);
    counts.reserve(route_.size());
    for (const RouteNode& node : route_) {
      dense_split_row(node, row.data());
      const auto nonzeros =
          static_cast<std::size_t>(std::count_if(row.begin(), row.end(), [](float w) { return w != 0.0f; }));
      if (2 * nonzeros < d) {  // sparse: 8 bytes per non-zero beat 4 per coordinate
        counts.push_back(static_cast<std::uint32_t>(nonzeros));
        for (std::size_t j = 0; j < d; ++j)
          if (row[j] != 0.0f) {
            coordinates.push_back(static_cast<std::uint32_t>(j));
            values.push_back(row[j]);
          }
      } else {
        counts.push_back(static_cast<std::uint32_t>(d));
        values.insert(values.end(), row.begin(), row.end());
      }
    }
    out.write_vector<std::uint32_t>(counts);
    out.write_vector<std::uint32_t>(coordinates);
    out.write_vector<float>(values);
  }
  out.write_vector<std::int32_t>(left_);
  out.write_vector<std::int32_t>(right_);
  out.write_vector<std::int32_t>(leaf_sizes_);
  out.write_vector<std::int32_t>(leaf_offsets_);
  out.write_vector<std::int32_t>(leaf_classes_);
  out.write_vector<float>(leaf_probs_);
}

LinearSplitTree LinearSplitTree::read(BinaryReader& in, const std::string& where, SplitRowLayout layout) {
  auto fail = [&](const std::string& what, const std::string& problem) { in.fail(at_position(where, what), problem); };
  LinearSplitTree t;
  const auto dim = in.read_pod<std::uint32_t>();
  const auto num_classes = in.read_pod<std::uint32_t>();
  const auto root = in.read_pod<std::int32_t>();
  if (dim == 0 || dim > (1u << 24)) fail("header", "dimension " + std::to_string(dim) + " is invalid");
  if (num_classes == 0 || num_classes > static_cast<std::uint32_t>(std::numeric_limits<std::int32_t>::max()))
    fail("header", "class count " + std::to_string(num_classes) + " is invalid");
  t.biases_ = in.read_vector<float>(-1, at_position(where, "biases"));
  const std::size_t ns = t.biases_.size();
  if (ns >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) fail("header", "too many split nodes");
  t.dim_ = static_cast<int>(dim);
  if (layout == SplitRowLayout::kCompactSplitRows) {  // row by row into the compact routing copy
    const auto counts =
        in.read_vector<std::uint32_t>(static_cast<std::int64_t>(ns), at_position(where, "split counts"));
    const auto coordinates = in.read_vector<std::uint32_t>(-1, at_position(where, "split coordinates"));
    const auto values = in.read_vector<float>(-1, at_position(where, "split values"));
    std::size_t next_coordinate = 0, next_value = 0;
    std::vector<float> row;
    std::vector<RouteEntry> scratch;
    for (std::size_t i = 0; i < ns; ++i) {
      const auto split = [i] { return "split " + std::to_string(i); };  // built only for a message
      const std::size_t count = counts[i];
      if (count > dim) fail(split(), std::to_string(count) + " weights for dimension " + std::to_string(dim));
      if (count > values.size() - next_value) fail(split(), "split values run out");
      const float* v = values.data() + next_value;
      next_value += count;
      for (std::size_t k = 0; k < count; ++k)
        if (!std::isfinite(v[k])) fail(split(), "non-finite weight");
      if (count == dim) {
        t.add_route_node(i, v, scratch);
        continue;
      }
      if (count > coordinates.size() - next_coordinate) fail(split(), "split coordinates run out");
      const std::uint32_t* c = coordinates.data() + next_coordinate;
      next_coordinate += count;
      for (std::size_t k = 0; k < count; ++k)
        if (c[k] >= dim || (k > 0 && c[k] <= c[k - 1]))
          fail(split(), "coordinate " + std::to_string(c[k]) + " is out of range or out of order");
      t.add_sparse_route_node(i, c, v, count, scratch, row);  // no dense row for a sparse split
    }
    if (next_coordinate != coordinates.size() || next_value != values.size())
      fail("split values", "more coordinates or values than the splits use");
  } else {  // The dense normals (write_vector layout), one row at a time into the compact routing copy.
    const std::uint64_t count = in.read_pod<std::uint64_t>();
    if (count != static_cast<std::uint64_t>(ns) * dim)
      fail("weights",
           std::to_string(count) + " values for " + std::to_string(ns) + " splits of dimension " + std::to_string(dim));
    if (count > in.remaining() / sizeof(float)) fail("weights", "truncated");
    std::vector<float> row(dim);
    std::vector<RouteEntry> scratch;
    for (std::size_t i = 0; i < ns; ++i) {
      in.read_bytes(row.data(), dim * sizeof(float));
      for (std::size_t j = 0; j < dim; ++j)
        if (!std::isfinite(row[j])) fail("split " + std::to_string(i), "non-finite weight");
      t.add_route_node(i, row.data(), scratch);
    }
  }
  t.left_ = in.read_vector<std::int32_t>(static_cast<std::int64_t>(ns), at_position(where, "left children"));
  t.right_ = in.read_vector<std::int32_t>(static_cast<std::int64_t>(ns), at_position(where, "right children"));
  t.leaf_sizes_ = in.read_vector<std::int32_t>(static_cast<std::int64_t>(ns + 1), at_position(where, "leaf sizes"));
  t.leaf_offsets_ = in.read_vector<std::int32_t>(static_cast<std::int64_t>(ns + 2), at_position(where, "leaf offsets"));
  t.leaf_classes_ = in.read_vector<std::int32_t>(-1, at_position(where, "leaf classes"));
  t.leaf_probs_ = in.read_vector<float>(static_cast<std::int64_t>(t.leaf_classes_.size()),
                                        at_position(where, "leaf probabilities"));
  const std::size_t nl = ns + 1;

  // Structure: root, child codes in range, each node referenced exactly once, child splits after their parent.
  if (root != (ns > 0 ? 0 : -1)) fail("header", "root code " + std::to_string(root) + " is invalid");
  std::vector<std::uint8_t> split_refs(ns, 0), leaf_refs(nl, 0);
  std::vector<int> split_depth(ns, 0);
  int depth = 0;
  for (std::size_t i = 0; i < ns; ++i) {
    for (const std::int32_t code : {t.left_[i], t.right_[i]}) {
      const std::string node = "split " + std::to_string(i);
      if (code >= 0) {
        if (static_cast<std::size_t>(code) <= i || static_cast<std::size_t>(code) >= ns)
          fail(node, "child split " + std::to_string(code) + " is out of order or out of range");
        if (split_refs[static_cast<std::size_t>(code)]++)
          fail(node, "split " + std::to_string(code) + " has two parents");
        split_depth[static_cast<std::size_t>(code)] = split_depth[i] + 1;
      } else {
        const std::int64_t leaf = -1 - static_cast<std::int64_t>(code);
        if (leaf >= static_cast<std::int64_t>(nl)) fail(node, "child leaf " + std::to_string(leaf) + " out of range");
        if (leaf_refs[static_cast<std::size_t>(leaf)]++)
          fail(node, "leaf " + std::to_string(leaf) + " has two parents");
        depth = std::max(depth, split_depth[i] + 1);
      }
    }
    if (!std::isfinite(t.biases_[i])) fail("split " + std::to_string(i), "non-finite bias");
  }
  for (std::size_t i = 1; i < ns; ++i)
    if (!split_refs[i]) fail("split " + std::to_string(i), "unreachable");
  if (ns > 0)
    for (std::size_t l = 0; l < nl; ++l)
      if (!leaf_refs[l]) fail("leaf " + std::to_string(l), "unreachable");
  // Leaves: CSR offsets, class ids, probabilities.
  if (t.leaf_offsets_[0] != 0) fail("leaf 0", "offsets must start at 0");
  for (std::size_t l = 0; l < nl; ++l) {
    const std::string leaf = "leaf " + std::to_string(l);
    if (t.leaf_offsets_[l + 1] <= t.leaf_offsets_[l]) fail(leaf, "empty or decreasing offsets");
    if (t.leaf_sizes_[l] < 1) fail(leaf, "non-positive sample count");
  }
  if (static_cast<std::size_t>(t.leaf_offsets_[nl]) != t.leaf_classes_.size())
    fail("leaf offsets", "last offset " + std::to_string(t.leaf_offsets_[nl]) + " does not match " +
                             std::to_string(t.leaf_classes_.size()) + " entries");
  for (std::size_t k = 0; k < t.leaf_classes_.size(); ++k) {
    if (t.leaf_classes_[k] < 0 || static_cast<std::uint32_t>(t.leaf_classes_[k]) >= num_classes)
      fail("leaf entry " + std::to_string(k), "class " + std::to_string(t.leaf_classes_[k]) + " out of range");
    const float p = t.leaf_probs_[k];
    if (!(p > 0.0f && p <= 1.0f)) fail("leaf entry " + std::to_string(k), "probability outside (0, 1]");
  }
  t.dim_ = static_cast<int>(dim);
  t.num_classes_ = static_cast<int>(num_classes);
  t.root_ = root;
  t.depth_ = depth;
  t.link_route_nodes();
  return t;
}

void LinearSplitTree::save(const std::filesystem::path& path) const {
  if (empty()) throw Error(path.string() + ": cannot save an empty tree");
  BinaryWriter out;
  write(out);
  write_binary_file(path, kTreeFormat, kTreeVersion, out);
}

LinearSplitTree LinearSplitTree::load(const std::filesystem::path& path) {
  std::uint32_t version = 0;
  BinaryReader in = read_binary_file(path, kTreeFormat, 1, kTreeVersion, version);
  LinearSplitTree t = read(in, "", split_row_layout(version, 2));
  in.expect_end();
  return t;
}

}  // namespace mrf3d

#include "mrf3d/retrieval/rtf_index.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <span>

#include "mrf3d/retrieval/build_knn_graph.h"
#include "mrf3d/retrieval/distance_agreement_weights.h"
#include "mrf3d/retrieval/relative_edge_weights.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d {

namespace {
constexpr char kIndexFormat[] = "mrf3d.rtf_index";
constexpr std::uint32_t kIndexVersion = 3;  // 3: compact split rows, zstd (2: dense rows, zlib; still read)
constexpr int kZstdLevel = 3;               // zstd's default: 440 MB of depth-14 trees pack in ~1 s

// Voxel of a point in a d³ grid over [lo, lo + size] (clamped), as x + d (y + d z).
int voxel_of(const Eigen::Vector3f& p, const Eigen::Vector3f& lo, const Eigen::Vector3f& size, int d) {
  int id = 0, stride = 1;
  for (int a = 0; a < 3; ++a) {
    const float t = size[a] > 0 ? (p[a] - lo[a]) / size[a] : 0.0f;
    const int c = std::clamp(static_cast<int>(std::floor(t * static_cast<float>(d))), 0, d - 1);
    id += c * stride;
    stride *= d;
  }
  return id;
}

Eigen::Vector3f voxel_centre(int id, const Eigen::Vector3f& lo, const Eigen::Vector3f& size, int d) {
  Eigen::Vector3f p;
  for (int a = 0; a < 3; ++a) {
    p[a] = lo[a] + (static_cast<float>(id % d) + 0.5f) * size[a] / static_cast<float>(d);
    id /= d;
  }
  return p;
}

std::vector<LinearSplitTree> train_trees(const RowMatrixXf& X, const std::vector<std::int32_t>& labels, int num_classes,
                                         int trees, int depth, float fraction, const RtfIndexOptions& o, Rng& rng) {
  ForestOptions fo;
  fo.num_trees = trees;
  fo.tree.max_depth = depth;
  fo.tree.optimize_threshold = o.optimize_threshold;
  fo.tree.max_eval_samples = o.max_eval_samples;
  fo.bootstrap = false;
  fo.sample_fraction = fraction;
  const RandomObliqueSplitProposer proposer(o.split);
  Forest forest;
  forest.train(X, labels, num_classes, proposer, fo, rng);
  std::vector<LinearSplitTree> out;
  out.reserve(static_cast<std::size_t>(forest.num_trees()));
  for (int t = 0; t < forest.num_trees(); ++t) out.push_back(forest.tree(t));
  return out;
}

void check_options(const RtfIndexOptions& o) {
  auto bad = [](const std::string& what) { throw Error("RtfIndexOptions: " + what); };
  if (o.unary_trees < 1 || o.voxel_trees < 1) bad("tree counts must be >= 1");
  if (o.unary_depth < 1 || o.unary_depth > 30 || o.voxel_depth < 1 || o.voxel_depth > 30)
    bad("depths must be in 1..30");
  if (o.voxel_grid < 1 || o.voxel_grid > 16) bad("voxel_grid must be in 1..16");
  if (!(o.sample_fraction > 0.0f && o.sample_fraction <= 1.0f)) bad("sample_fraction must be in (0, 1]");
  if (!(o.lambda > 0.0 && o.lambda <= 1.0)) bad("lambda must be in (0, 1]");
  if (o.neighbours < 1) bad("neighbours must be >= 1");
  if (!(o.unary_floor >= 0.0) || !std::isfinite(o.unary_floor)) bad("unary_floor must be finite and >= 0");
  if (o.rerank_candidates < 0 || o.max_features_per_model < 0 || o.max_eval_samples < 0 || o.unary_dense_per_model < 0)
    bad("negative count");
}

void write_options(BinaryWriter& w, const RtfIndexOptions& o) {
  for (int v : {o.unary_trees, o.unary_depth, o.voxel_grid, o.voxel_trees, o.voxel_depth, o.split.num_directions,
                o.split.thresholds_per_direction, o.split.nonzeros, o.split.mean_difference_directions,
                static_cast<int>(o.optimize_threshold), o.max_eval_samples, o.max_features_per_model, o.neighbours,
                o.rerank_candidates, static_cast<int>(o.balance_models), o.unary_dense_per_model,
                static_cast<int>(o.voxel_dense), static_cast<int>(o.chance_normalize)})
    w.write_pod<std::int32_t>(v);
  w.write_pod<float>(o.sample_fraction);
  w.write_pod<double>(o.lambda);
  w.write_pod<double>(o.unary_floor);
}

// version: the file's (2 has no unary floor: its indexes were searched with the plain sum, and still are).
RtfIndexOptions read_options(BinaryReader& r, std::uint32_t version) {
  RtfIndexOptions o;
  for (int* v : {&o.unary_trees, &o.unary_depth, &o.voxel_grid, &o.voxel_trees, &o.voxel_depth, &o.split.num_directions,
                 &o.split.thresholds_per_direction, &o.split.nonzeros, &o.split.mean_difference_directions})
    *v = r.read_pod<std::int32_t>();
  o.optimize_threshold = r.read_pod<std::int32_t>() != 0;
  for (int* v : {&o.max_eval_samples, &o.max_features_per_model, &o.neighbours, &o.rerank_candidates})
    *v = r.read_pod<std::int32_t>();
  o.balance_models = r.read_pod<std::int32_t>() != 0;
  o.unary_dense_per_model = r.read_pod<std::int32_t>();
  o.voxel_dense = r.read_pod<std::int32_t>() != 0;
  o.chance_normalize = r.read_pod<std::int32_t>() != 0;
  o.sample_fraction = r.read_pod<float>();
  o.lambda = r.read_pod<double>();
  o.unary_floor = version >= 3 ? r.read_pod<double>() : 0.0;
  try {
    check_options(o);
  } catch (const Error& e) {
    r.fail("options", e.what());
  }
  return o;
}
}  // namespace

void RtfIndex::add_model(const std::string& name, const std::string& category,
                         const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions,
                         const RowMatrixXf& dense_descriptors, const Points3f& dense_positions) {
  if (built()) throw Error("RtfIndex: add_model after build (reset first)");
  if (descriptors.rows() < 1) throw InputError(name, "", "no features (no keypoints found)");
  if (positions.rows() != descriptors.rows())
    throw InputError(
        name, "",
        std::to_string(positions.rows()) + " positions for " + std::to_string(descriptors.rows()) + " descriptors");
  if (!pending_descriptors_.empty() && descriptors.cols() != pending_descriptors_.front().cols())
    throw InputError(name, "",
                     "descriptor dimension " + std::to_string(descriptors.cols()) + ", the index has " +
                         std::to_string(pending_descriptors_.front().cols()));
  if (!descriptors.allFinite() || !positions.allFinite()) throw InputError(name, "", "non-finite feature values");
  if (dense_positions.rows() != dense_descriptors.rows() ||
      (dense_descriptors.rows() > 0 && dense_descriptors.cols() != descriptors.cols()))
    throw InputError(name, "", "dense features: mismatched rows or dimension");
  if (!dense_descriptors.allFinite() || !dense_positions.allFinite())
    throw InputError(name, "", "non-finite dense feature values");
  names_.push_back(name);
  categories_.push_back(category);
  pending_descriptors_.emplace_back(descriptors);
  pending_positions_.push_back(positions);
  pending_dense_descriptors_.push_back(dense_descriptors);
  pending_dense_positions_.push_back(dense_positions);
}

void RtfIndex::build(const RtfIndexOptions& options, Rng& rng, const std::function<void(int, int)>& progress) {
  check_options(options);
  if (built()) throw Error("RtfIndex: already built (reset first)");
  const int N = num_models();
  if (N < 2) throw Error("RtfIndex: at least 2 models are needed, got " + std::to_string(N));
  options_ = options;
  dim_ = static_cast<int>(pending_descriptors_.front().cols());
  const std::uint64_t seed = rng();
  // Per-model feature subsets (seeded), bounding boxes.
  std::vector<std::vector<std::int32_t>> keep(static_cast<std::size_t>(N));
  box_min_.assign(static_cast<std::size_t>(N), Eigen::Vector3f::Zero());
  box_size_.assign(static_cast<std::size_t>(N), Eigen::Vector3f::Zero());
  std::int64_t total = 0;
  for (int n = 0; n < N; ++n) {
    const auto m = static_cast<std::int32_t>(pending_descriptors_[static_cast<std::size_t>(n)].rows());
    auto& k = keep[static_cast<std::size_t>(n)];
    k.resize(static_cast<std::size_t>(m));
    std::iota(k.begin(), k.end(), 0);
    if (options.max_features_per_model > 0 && m > options.max_features_per_model) {
      Rng r = derive_rng(seed, 1000000 + static_cast<std::uint64_t>(n));
      std::shuffle(k.begin(), k.end(), r);
      k.resize(static_cast<std::size_t>(options.max_features_per_model));
      std::sort(k.begin(), k.end());
    }
    const Points3f& p = pending_positions_[static_cast<std::size_t>(n)];
    const Points3f& pd = pending_dense_positions_[static_cast<std::size_t>(n)];
    Eigen::Vector3f lo = p.colwise().minCoeff().transpose(), hi = p.colwise().maxCoeff().transpose();
    if (pd.rows() > 0) {
      lo = lo.cwiseMin(pd.colwise().minCoeff().transpose());
      hi = hi.cwiseMax(pd.colwise().maxCoeff().transpose());
    }
    box_min_[static_cast<std::size_t>(n)] = lo;
    box_size_[static_cast<std::size_t>(n)] = hi - lo;
    total += static_cast<std::int64_t>(k.size());
  }
  // Dense features for the unary: a seeded subsample per model.
  std::vector<std::vector<std::int32_t>> keep_dense(static_cast<std::size_t>(N));
  for (int n = 0; n < N; ++n) {
    const auto m = static_cast<std::int32_t>(pending_dense_descriptors_[static_cast<std::size_t>(n)].rows());
    auto& k = keep_dense[static_cast<std::size_t>(n)];
    if (options.unary_dense_per_model == 0 || m == 0) continue;
    k.resize(static_cast<std::size_t>(m));
    std::iota(k.begin(), k.end(), 0);
    if (m > options.unary_dense_per_model) {
      Rng r = derive_rng(seed, 2000000 + static_cast<std::uint64_t>(n));
      std::shuffle(k.begin(), k.end(), r);
      k.resize(static_cast<std::size_t>(options.unary_dense_per_model));
      std::sort(k.begin(), k.end());
    }
    total += static_cast<std::int64_t>(k.size());
  }
  // Unary forest on all kept features, labelled by model.
  RowMatrixXf X(total, dim_);
  std::vector<std::int32_t> labels(static_cast<std::size_t>(total));
  {
    Eigen::Index row = 0;
    for (int n = 0; n < N; ++n)
      for (std::int32_t i : keep[static_cast<std::size_t>(n)]) {
        X.row(row) = pending_descriptors_[static_cast<std::size_t>(n)].row(i);
        labels[static_cast<std::size_t>(row++)] = n;
      }
    for (int n = 0; n < N; ++n)
      for (std::int32_t i : keep_dense[static_cast<std::size_t>(n)]) {
        X.row(row) = pending_dense_descriptors_[static_cast<std::size_t>(n)].row(i);
        labels[static_cast<std::size_t>(row++)] = n;
      }
  }
  const int steps = N + 1;
  if (progress) progress(0, steps);
  Rng unary_rng = derive_rng(seed, 0);
  unary_ =
      train_trees(X, labels, N, options.unary_trees, options.unary_depth, options.sample_fraction, options, unary_rng);
  num_training_features_ = total;
  model_weights_.assign(static_cast<std::size_t>(N), 1.0f);
  if (options.balance_models)
    for (int n = 0; n < N; ++n)
      model_weights_[static_cast<std::size_t>(n)] =
          static_cast<float>(static_cast<double>(total) / N /
                             static_cast<double>(keep[static_cast<std::size_t>(n)].size() +
                                                 keep_dense[static_cast<std::size_t>(n)].size()));
  X.resize(0, 0);
  if (progress) progress(1, steps);
  // Voxel forests, one per model.
  const int d = options.voxel_grid, voxels = d * d * d;
  voxel_.assign(static_cast<std::size_t>(N), {});
  std::vector<double> chance(static_cast<std::size_t>(N), 0.0);
  for (int n = 0; n < N; ++n) {
    const auto& k = keep[static_cast<std::size_t>(n)];
    const RowMatrixXf& Dd = pending_dense_descriptors_[static_cast<std::size_t>(n)];
    const Points3f& Pd = pending_dense_positions_[static_cast<std::size_t>(n)];
    const Eigen::Index extra = options.voxel_dense ? Dd.rows() : 0;
    RowMatrixXf Xn(static_cast<Eigen::Index>(k.size()) + extra, dim_);
    std::vector<std::int32_t> vn(static_cast<std::size_t>(Xn.rows()));
    for (std::size_t r = 0; r < k.size(); ++r) {
      Xn.row(static_cast<Eigen::Index>(r)) = pending_descriptors_[static_cast<std::size_t>(n)].row(k[r]);
      vn[r] = voxel_of(pending_positions_[static_cast<std::size_t>(n)].row(k[r]).transpose(),
                       box_min_[static_cast<std::size_t>(n)], box_size_[static_cast<std::size_t>(n)], d);
    }
    for (Eigen::Index r = 0; r < extra; ++r) {
      const Eigen::Index row = static_cast<Eigen::Index>(k.size()) + r;
      Xn.row(row) = Dd.row(r);
      vn[static_cast<std::size_t>(row)] = voxel_of(Pd.row(r).transpose(), box_min_[static_cast<std::size_t>(n)],
                                                   box_size_[static_cast<std::size_t>(n)], d);
    }
    {  // Mean distance of two random matches: Σ_ab h_a h_b ‖c_a − c_b‖ over the voxel histogram h.
      std::vector<double> h(static_cast<std::size_t>(voxels), 0.0);
      for (std::int32_t v : vn) h[static_cast<std::size_t>(v)] += 1.0 / static_cast<double>(vn.size());
      double e = 0;
      for (int a = 0; a < voxels; ++a) {
        if (h[static_cast<std::size_t>(a)] == 0) continue;
        const Eigen::Vector3f ca =
            voxel_centre(a, box_min_[static_cast<std::size_t>(n)], box_size_[static_cast<std::size_t>(n)], d);
        for (int b = 0; b < voxels; ++b)
          if (h[static_cast<std::size_t>(b)] > 0)
            e +=
                h[static_cast<std::size_t>(a)] * h[static_cast<std::size_t>(b)] *
                (ca - voxel_centre(b, box_min_[static_cast<std::size_t>(n)], box_size_[static_cast<std::size_t>(n)], d))
                    .norm();
      }
      chance[static_cast<std::size_t>(n)] = e;
    }
    Rng vr = derive_rng(seed, 1 + static_cast<std::uint64_t>(n));
    voxel_[static_cast<std::size_t>(n)] =
        train_trees(Xn, vn, voxels, options.voxel_trees, options.voxel_depth, 1.0f, options, vr);
    if (progress) progress(n + 2, steps);
  }
  // Edge scales: 1 / diagonal, or (chance-normalised) mean_m(chance_m / diag_m) / chance_n.
  edge_scales_.assign(static_cast<std::size_t>(N), 0.0f);
  double mean_rel = 0;
  int counted = 0;
  for (int n = 0; n < N; ++n) {
    const double diag = box_size_[static_cast<std::size_t>(n)].norm();
    if (diag > 0 && chance[static_cast<std::size_t>(n)] > 0) {
      mean_rel += chance[static_cast<std::size_t>(n)] / diag;
      ++counted;
    }
  }
  mean_rel = counted ? mean_rel / counted : 0;
  for (int n = 0; n < N; ++n) {
    const double diag = box_size_[static_cast<std::size_t>(n)].norm();
    const double c = chance[static_cast<std::size_t>(n)];
    edge_scales_[static_cast<std::size_t>(n)] = static_cast<float>(
        options.chance_normalize && c > 0 && mean_rel > 0 ? mean_rel / c : (diag > 0 ? 1.0 / diag : 0.0));
  }
  pending_descriptors_.clear();
  pending_descriptors_.shrink_to_fit();
  pending_positions_.clear();
  pending_positions_.shrink_to_fit();
  pending_dense_descriptors_.clear();
  pending_dense_descriptors_.shrink_to_fit();
  pending_dense_positions_.clear();
  pending_dense_positions_.shrink_to_fit();
}

void RtfIndex::set_unary_floor(double floor) {
  RtfIndexOptions o = options_;
  o.unary_floor = floor;
  check_options(o);
  options_ = o;
}

void RtfIndex::set_agreement_weight(double kappa) {
  if (!(kappa >= 0) || !std::isfinite(kappa))
    throw Error("RtfIndex: the agreement weight must be finite and >= 0, got " + std::to_string(kappa));
  agreement_weight_ = kappa;
}

void RtfIndex::set_rerank_candidates(int candidates) {
  if (candidates < 0) throw Error("RtfIndex: rerank candidates must be >= 0, got " + std::to_string(candidates));
  options_.rerank_candidates = candidates;
}

void RtfIndex::unary_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, RowMatrixXf& mu) const {
  const int N = num_models();
  const Eigen::Index M = descriptors.rows();
  const std::size_t T = unary_.size();
  mu.setZero(M, N);
  // Tree-major routing: a tree's nodes stay cached while every descriptor passes through it (the whole forest
  // does not fit a cache); then per descriptor the leaves add up in tree order, as one pass per descriptor did.
  std::vector<std::int32_t> leaves(T * static_cast<std::size_t>(M));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, T, 1), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t)
      unary_[t].leaf_indices_unchecked(descriptors.data(), descriptors.outerStride(), static_cast<std::size_t>(M),
                                       leaves.data() + t * static_cast<std::size_t>(M));
  });
  const float w = 1.0f / static_cast<float>(T);
  const auto floor = static_cast<float>(options_.unary_floor);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, M, 16), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      float* out = mu.data() + i * N;
      auto leaf_of = [&](std::size_t t) {
        return leaves[t * static_cast<std::size_t>(M) + static_cast<std::size_t>(i)];
      };
      constexpr std::size_t kAhead = 8;  // trees whose leaf offsets are fetched ahead of their turn
      for (std::size_t t = 0; t < std::min(kAhead, T); ++t) unary_[t].prefetch_leaf(leaf_of(t));
      for (std::size_t t = 0; t < T; ++t) {
        if (t + kAhead < T) unary_[t + kAhead].prefetch_leaf(leaf_of(t + kAhead));
        const LeafDistribution leaf = unary_[t].leaf_distribution(leaf_of(t));
        for (std::size_t c = 0; c < leaf.classes.size(); ++c) out[leaf.classes[c]] += w * leaf.probabilities[c];
      }
      for (int n = 0; n < N; ++n) out[n] *= model_weights_[static_cast<std::size_t>(n)];
      if (floor > 0.0f)  // most models get no vote from a keypoint: log1p(0) = 0 needs no call
        for (int n = 0; n < N; ++n)
          if (out[n] > 0.0f) out[n] = std::log1p(out[n] / floor);
    }
  });
}

void RtfIndex::match_points(int n, const Eigen::Ref<const RowMatrixXf>& descriptors, Points3f& matched) const {
  const auto& trees = voxel_.at(static_cast<std::size_t>(n));
  const int d = options_.voxel_grid, voxels = d * d * d;
  const auto M = static_cast<std::size_t>(descriptors.rows());
  matched.resize(descriptors.rows(), 3);
  const std::size_t T = trees.size();
  std::vector<std::int32_t> leaves(T * M);
  for (const auto& tree : trees) tree.prefetch_all();  // cold: one streaming pass instead of a miss per deep node
  for (std::size_t t = 0; t < T; ++t)
    trees[t].leaf_indices_unchecked(descriptors.data(), descriptors.outerStride(), M, leaves.data() + t * M);
  // The leaves' histograms are sparse (a few voxels each of d³ = 512): only the voxels they touch are summed,
  // compared and cleared, instead of three passes over all d³ per feature.
  // A voxel enters `touched` on its first vote without a branch (the slot is written every time, the count moves
  // only then): the branch on h == 0 was mispredicted about half the time.
  std::vector<float> hist(static_cast<std::size_t>(voxels), 0.0f);
  std::vector<std::int32_t> touched(static_cast<std::size_t>(voxels) + 1);
  for (std::size_t i = 0; i < M; ++i) {
    std::size_t num_touched = 0;
    for (std::size_t t = 0; t < T; ++t) {
      const LeafDistribution leaf = trees[t].leaf_distribution(leaves[t * M + i]);
      for (std::size_t c = 0; c < leaf.classes.size(); ++c) {
        float& h = hist[static_cast<std::size_t>(leaf.classes[c])];
        touched[num_touched] = leaf.classes[c];
        num_touched += h == 0.0f ? 1 : 0;
        h += leaf.probabilities[c];
      }
    }
    int best = 0;  // the largest sum, ties to the lowest voxel id (voxel 0 when nothing is positive)
    float best_sum = 0.0f;
    for (const std::int32_t v : std::span(touched.data(), num_touched)) {
      const float h = hist[static_cast<std::size_t>(v)];
      if (h > best_sum || (h == best_sum && h > 0.0f && v < best)) {
        best_sum = h;
        best = v;
      }
      hist[static_cast<std::size_t>(v)] = 0.0f;
    }
    matched.row(static_cast<Eigen::Index>(i)) =
        voxel_centre(best, box_min_[static_cast<std::size_t>(n)], box_size_[static_cast<std::size_t>(n)], d)
            .transpose();
  }
}

void RtfIndex::agreement_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions,
                                const RowMatrixXf& mu, const std::vector<RetrievalHit>& hits, int C,
                                const QuadraticMrfOptions& io, RtfSearchStats& st,
                                std::vector<QuadraticMrfSolution>& solved) const {
  const auto M = static_cast<std::size_t>(descriptors.rows());
  st.edges = static_cast<int>(M * (M - 1) / 2);  // the complete graph
  const Eigen::MatrixXd query_z = standardized_pair_distances(positions);
  tbb::parallel_for(tbb::blocked_range<int>(0, C, 1), [&](const tbb::blocked_range<int>& r) {
    std::vector<float> mun(M);
    Points3f v;
    for (int c = r.begin(); c < r.end(); ++c) {
      const int n = hits[static_cast<std::size_t>(c)].model;
      match_points(n, descriptors, v);
      for (std::size_t i = 0; i < M; ++i) mun[i] = mu(static_cast<Eigen::Index>(i), n);
      solved[static_cast<std::size_t>(c)] =
          solve_quadratic_mrf(mun, distance_agreement_weights(query_z, v, agreement_weight_), io);
    }
  });
}

void RtfIndex::spread_scores(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions,
                             const RowMatrixXf& mu, const std::vector<RetrievalHit>& hits, int C,
                             const QuadraticMrfOptions& io, RtfSearchStats& st,
                             std::vector<QuadraticMrfSolution>& solved) const {
  const std::vector<GraphEdge> edges = build_knn_graph(positions, options_.neighbours);
  st.edges = static_cast<int>(edges.size());
  const auto M = static_cast<std::size_t>(descriptors.rows());
  std::vector<Points3f> matched(static_cast<std::size_t>(C));
  std::vector<double> chance(static_cast<std::size_t>(C), 0.0);
  const bool query_chance = pairwise_chance_ == PairwiseChance::query;
  tbb::parallel_for(tbb::blocked_range<int>(0, C, 1), [&](const tbb::blocked_range<int>& r) {
    for (int c = r.begin(); c < r.end(); ++c) {
      match_points(hits[static_cast<std::size_t>(c)].model, descriptors, matched[static_cast<std::size_t>(c)]);
      if (query_chance) chance[static_cast<std::size_t>(c)] = mean_pair_distance(matched[static_cast<std::size_t>(c)]);
    }
  });
  double rho = 0;  // query chance: the weights' scale, the median of cⁿ times the index's scale
  if (query_chance) {
    std::vector<double> scaled;
    for (int c = 0; c < C; ++c)
      if (chance[static_cast<std::size_t>(c)] > 0)
        scaled.push_back(chance[static_cast<std::size_t>(c)] *
                         edge_scales_[static_cast<std::size_t>(hits[static_cast<std::size_t>(c)].model)]);
    if (!scaled.empty()) {
      std::nth_element(scaled.begin(), scaled.begin() + static_cast<std::ptrdiff_t>(scaled.size() / 2), scaled.end());
      rho = scaled[scaled.size() / 2];
    }
  }
  tbb::parallel_for(tbb::blocked_range<int>(0, C, 1), [&](const tbb::blocked_range<int>& r) {
    std::vector<float> mun(M);
    for (int c = r.begin(); c < r.end(); ++c) {
      const int n = hits[static_cast<std::size_t>(c)].model;
      const Points3f& v = matched[static_cast<std::size_t>(c)];
      const std::vector<float> w = query_chance
                                       ? relative_edge_weights(v, edges, chance[static_cast<std::size_t>(c)], rho)
                                       : scaled_edge_lengths(v, edges, edge_scales_[static_cast<std::size_t>(n)]);
      for (std::size_t i = 0; i < M; ++i) mun[i] = mu(static_cast<Eigen::Index>(i), n);
      solved[static_cast<std::size_t>(c)] = solve_quadratic_mrf(mun, edges, w, io);
    }
  });
}

std::vector<RetrievalHit> RtfIndex::search(const Eigen::Ref<const RowMatrixXf>& descriptors, const Points3f& positions,
                                           int k, double lambda, RtfSearchStats* stats) const {
  if (!built()) throw Error("RtfIndex: the index is empty (build or load it first)");
  if (descriptors.rows() < 1) throw InputError("query", "", "no features (no keypoints found)");
  if (descriptors.cols() != dim_)
    throw InputError(
        "query", "",
        "descriptor dimension " + std::to_string(descriptors.cols()) + ", the index has " + std::to_string(dim_));
  if (positions.rows() != descriptors.rows())
    throw InputError(
        "query", "",
        std::to_string(positions.rows()) + " positions for " + std::to_string(descriptors.rows()) + " descriptors");
  if (k < 1) throw Error("RtfIndex::search: k must be >= 1");
  if (lambda < 0) lambda = options_.lambda;
  if (!(lambda > 0.0 && lambda <= 1.0)) throw Error("RtfIndex::search: lambda must be in (0, 1]");
  RtfSearchStats local;
  RtfSearchStats& st = stats ? *stats : local;
  st = {};
  const int N = num_models();
  const auto t0 = std::chrono::steady_clock::now();
  RowMatrixXf mu;
  unary_scores(descriptors, mu);
  const Eigen::VectorXd unary = mu.colwise().sum().transpose().cast<double>();
  st.unary_seconds = seconds_since(t0);
  // Unary order (ties by id).
  std::vector<int> order(static_cast<std::size_t>(N));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return unary[a] > unary[b]; });
  std::vector<RetrievalHit> hits(static_cast<std::size_t>(N));
  for (int r = 0; r < N; ++r)
    hits[static_cast<std::size_t>(r)] = {order[static_cast<std::size_t>(r)], unary[order[static_cast<std::size_t>(r)]]};
  if (lambda < 1.0) {
    const auto t1 = std::chrono::steady_clock::now();
    const int C = options_.rerank_candidates > 0 ? std::min(N, options_.rerank_candidates) : N;
    QuadraticMrfOptions io;
    io.lambda = lambda;
    std::vector<QuadraticMrfSolution> solved(static_cast<std::size_t>(C));
    if (pairwise_term_ == PairwiseTerm::distance_agreement)
      agreement_scores(descriptors, positions, mu, hits, C, io, st, solved);
    else
      spread_scores(descriptors, positions, mu, hits, C, io, st, solved);
    for (int c = 0; c < C; ++c) {
      hits[static_cast<std::size_t>(c)].score = solved[static_cast<std::size_t>(c)].score;
      st.max_cg_iterations = std::max(st.max_cg_iterations, solved[static_cast<std::size_t>(c)].iterations);
      st.max_cg_error = std::max(st.max_cg_error, solved[static_cast<std::size_t>(c)].error);
    }
    std::stable_sort(hits.begin(), hits.begin() + C, [](const RetrievalHit& a, const RetrievalHit& b) {
      return a.score > b.score || (a.score == b.score && a.model < b.model);
    });
    st.pairwise_seconds = seconds_since(t1);
  }
  hits.resize(static_cast<std::size_t>(std::min(k, N)));
  return hits;
}

void RtfIndex::reset() { *this = RtfIndex(); }

void RtfIndex::save(const std::filesystem::path& path) const {
  if (!built()) throw Error("RtfIndex: cannot save an empty index");
  // Every tree is its own zstd frame, so load() decompresses and validates trees in parallel, each through a
  // buffer that stays in cache, instead of one 440 MB inflate followed by a serial parse.
  std::vector<const LinearSplitTree*> all;
  for (const auto& t : unary_) all.push_back(&t);
  for (const auto& forest : voxel_)
    for (const auto& t : forest) all.push_back(&t);
  std::vector<std::vector<std::uint8_t>> frames(all.size());
  std::vector<std::uint64_t> raw_sizes(all.size());
  tbb::parallel_for(std::size_t{0}, all.size(), [&](std::size_t i) {
    BinaryWriter tree;
    all[i]->write(tree);
    const auto& raw = tree.bytes();
    frames[i].resize(ZSTD_compressBound(raw.size()));
    const std::size_t size = ZSTD_compress(frames[i].data(), frames[i].size(), raw.data(), raw.size(), kZstdLevel);
    if (ZSTD_isError(size))
      throw Error("RtfIndex: compression failed writing " + path.string() + ": " + ZSTD_getErrorName(size));
    frames[i].resize(size);
    raw_sizes[i] = raw.size();
  });

  BinaryWriter out;
  write_options(out, options_);
  out.write_pod<std::int32_t>(dim_);
  out.write_pod<std::int64_t>(num_training_features_);
  out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(num_models()));
  for (int n = 0; n < num_models(); ++n) {
    out.write_string(names_[static_cast<std::size_t>(n)]);
    out.write_string(categories_[static_cast<std::size_t>(n)]);
    for (int a = 0; a < 3; ++a) out.write_pod<float>(box_min_[static_cast<std::size_t>(n)][a]);
    for (int a = 0; a < 3; ++a) out.write_pod<float>(box_size_[static_cast<std::size_t>(n)][a]);
  }
  out.write_vector<float>(model_weights_);
  out.write_vector<float>(edge_scales_);
  out.write_string(metadata_);
  // The unary forest, then each model's voxel forest: a tree count, then per tree its raw size and zstd frame.
  std::size_t next = 0;
  auto write_forest = [&](std::size_t count) {
    out.write_pod<std::uint32_t>(static_cast<std::uint32_t>(count));
    for (std::size_t t = 0; t < count; ++t, ++next) {
      out.write_pod<std::uint64_t>(raw_sizes[next]);
      out.write_vector<std::uint8_t>(frames[next]);
    }
  };
  write_forest(unary_.size());
  for (const auto& forest : voxel_) write_forest(forest.size());
  write_binary_file(path, kIndexFormat, kIndexVersion, out);
}

void RtfIndex::read_tree_frames(BinaryReader& in, RtfIndex& idx, int voxels) {
  // The frames' views first (a serial walk over the payload), then every tree decompressed and validated in
  // parallel; a failure names the tree (TBB passes the first exception on).
  struct Frame {
    std::span<const std::uint8_t> bytes;  // the zstd frame, inside `in`
    std::uint64_t raw_size;               // the tree payload's size
    std::string where;                    // "unary tree 3", "voxel forest 7 tree 1"
    int classes;                          // the class count the tree must have
  };
  std::vector<Frame> frames;
  std::vector<std::size_t> forest_sizes;
  const auto N = static_cast<std::uint32_t>(idx.names_.size());
  for (std::uint32_t f = 0; f <= N; ++f) {
    const std::string forest = f == 0 ? "unary" : "voxel forest " + std::to_string(f - 1);
    const auto count = in.read_pod<std::uint32_t>();
    if (count < 1 || count > 100000) in.fail(forest, "bad tree count");
    forest_sizes.push_back(count);
    for (std::uint32_t t = 0; t < count; ++t) {
      const std::string where = forest + " tree " + std::to_string(t);
      const auto raw_size = in.read_pod<std::uint64_t>();
      const std::span<const std::uint8_t> bytes = in.view_byte_vector("compressed tree");
      // The frame header's own size must agree before a buffer of that size is allocated.
      if (raw_size > (std::uint64_t{1} << 34) || ZSTD_getFrameContentSize(bytes.data(), bytes.size()) != raw_size)
        in.fail(where, "implausible or inconsistent size");
      frames.push_back({bytes, raw_size, where, f == 0 ? static_cast<int>(N) : voxels});
    }
  }
  in.expect_end();
  std::vector<LinearSplitTree> trees(frames.size());
  tbb::parallel_for(std::size_t{0}, frames.size(), [&](std::size_t i) {
    const Frame& frame = frames[i];
    BinaryReader tree(static_cast<std::size_t>(frame.raw_size), in.source(), [&](std::span<std::uint8_t> raw) {
      const std::size_t got = ZSTD_decompress(raw.data(), raw.size(), frame.bytes.data(), frame.bytes.size());
      if (ZSTD_isError(got) || got != frame.raw_size) in.fail(frame.where, "the compressed tree does not decompress");
    });
    trees[i] = LinearSplitTree::read(tree, frame.where, LinearSplitTree::SplitRowLayout::kCompactSplitRows);
    tree.expect_end();
    if (trees[i].dim() != idx.dim_ || trees[i].num_classes() != frame.classes)
      in.fail(frame.where, "dimension or class count disagrees with the index");
  });
  auto next = std::make_move_iterator(trees.begin());
  idx.unary_.assign(next, next + static_cast<std::ptrdiff_t>(forest_sizes[0]));
  next += static_cast<std::ptrdiff_t>(forest_sizes[0]);
  for (std::uint32_t n = 0; n < N; ++n) {
    idx.voxel_.emplace_back(next, next + static_cast<std::ptrdiff_t>(forest_sizes[n + 1]));
    next += static_cast<std::ptrdiff_t>(forest_sizes[n + 1]);
  }
}

RtfIndex RtfIndex::load(const std::filesystem::path& path) {
  std::uint32_t version = 0;
  BinaryReader in = read_binary_file(path, kIndexFormat, 2, kIndexVersion, version);
  RtfIndex idx;
  idx.options_ = read_options(in, version);
  idx.dim_ = in.read_pod<std::int32_t>();
  idx.num_training_features_ = in.read_pod<std::int64_t>();
  const auto N = in.read_pod<std::uint32_t>();
  if (idx.dim_ < 1 || idx.dim_ > 1 << 16) in.fail("header", "bad descriptor dimension");
  if (N < 2 || N > in.remaining()) in.fail("header", "bad model count " + std::to_string(N));
  for (std::uint32_t n = 0; n < N; ++n) {
    idx.names_.push_back(in.read_string());
    idx.categories_.push_back(in.read_string());
    Eigen::Vector3f lo, size;
    for (int a = 0; a < 3; ++a) lo[a] = in.read_pod<float>();
    for (int a = 0; a < 3; ++a) size[a] = in.read_pod<float>();
    idx.box_min_.push_back(lo);
    idx.box_size_.push_back(size);
    if (!idx.box_min_.back().allFinite() || !idx.box_size_.back().allFinite() ||
        (idx.box_size_.back().array() < 0).any())
      in.fail("model " + std::to_string(n), "bad bounding box");
  }
  idx.model_weights_ = in.read_vector<float>(N, "model weights");
  for (float w : idx.model_weights_)
    if (!(w > 0.0f) || !std::isfinite(w)) in.fail("model weights", "not positive and finite");
  idx.edge_scales_ = in.read_vector<float>(N, "edge scales");
  for (float w : idx.edge_scales_)
    if (!(w >= 0.0f) || !std::isfinite(w)) in.fail("edge scales", "not non-negative and finite");
  idx.metadata_ = in.read_string();
  const int voxels = idx.options_.voxel_grid * idx.options_.voxel_grid * idx.options_.voxel_grid;
  if (version >= 3) {
    read_tree_frames(in, idx, voxels);
    return idx;
  }
  // Version 2: one zlib stream of every tree in dense-row layout.
  const auto raw_size = in.read_pod<std::uint64_t>();
  const std::span<const std::uint8_t> packed = in.view_byte_vector("compressed trees");
  in.expect_end();
  if (raw_size > (std::uint64_t{1} << 34)) in.fail("trees", "implausible size");
  BinaryReader trees(static_cast<std::size_t>(raw_size), path.string(), [&](std::span<std::uint8_t> raw) {
    uLongf got = static_cast<uLongf>(raw_size);
    if (uncompress(raw.data(), &got, packed.data(), static_cast<uLong>(packed.size())) != Z_OK || got != raw_size)
      in.fail("trees", "the compressed trees do not decompress");
  });
  auto read_forest = [&](const std::string& where, int dim, int classes) {
    const auto count = trees.read_pod<std::uint32_t>();
    if (count < 1 || count > 100000) trees.fail(where, "bad tree count");
    std::vector<LinearSplitTree> forest;
    for (std::uint32_t t = 0; t < count; ++t) {
      forest.push_back(LinearSplitTree::read(trees, where + " tree " + std::to_string(t),
                                             LinearSplitTree::SplitRowLayout::kDenseSplitRows));
      if (forest.back().dim() != dim || forest.back().num_classes() != classes)
        trees.fail(where + " tree " + std::to_string(t), "dimension or class count disagrees with the index");
    }
    return forest;
  };
  idx.unary_ = read_forest("unary", idx.dim_, static_cast<int>(N));
  for (std::uint32_t n = 0; n < N; ++n)
    idx.voxel_.push_back(read_forest("voxel forest " + std::to_string(n), idx.dim_, voxels));
  trees.expect_end();
  return idx;
}

}  // namespace mrf3d

#include "mrf3d/garment/learn_hamming_weights.h"

#include <tbb/parallel_for.h>

#include <Eigen/SparseCore>
#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "mrf3d/core/train_rank_svm.h"
#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// Bits of (R_s a ⊕ b) as a dense count vector of length dims: per bit (group empty), or summed per group of the
// cell columns (group[layer·R + ring], the same for every sector; group2 a second group the bit also counts in,
// for layer_ring, or empty) from the per-column mismatch counts. `columns` is scratch (bits_per_sector()).
void xor_features(const std::uint64_t* a, std::span<const std::uint64_t> b, const GarmentCodeLayout& l, int shift,
                  const std::vector<int>& group, const std::vector<int>& group2, std::vector<int>& columns,
                  std::vector<float>& out) {
  std::fill(out.begin(), out.end(), 0.0f);
  if (!group.empty()) {
    column_mismatch_counts(a, b.data(), l, shift, columns.data());
    for (std::size_t cell = 0; cell < columns.size(); ++cell) {
      out[static_cast<std::size_t>(group[cell])] += static_cast<float>(columns[cell]);
      if (!group2.empty()) out[static_cast<std::size_t>(group2[cell])] += static_cast<float>(columns[cell]);
    }
    return;
  }
  const int words = l.words(), wps = l.words_per_sector(), off = shift * wps, per_sector = l.bits_per_sector();
  for (int w = 0; w < words; ++w) {
    std::uint64_t x = a[(w - off + words) % words] ^ b[static_cast<std::size_t>(w)];
    while (x) {
      const int bit = std::countr_zero(x);
      x &= x - 1;
      if ((w % wps) * 64 + bit < per_sector) out[static_cast<std::size_t>(w) * 64 + bit] += 1.0f;
    }
  }
}

// The weight group(s) of each cell column (layer·R + ring) for a tying; empty for one weight per bit.
struct WeightGroups {
  std::vector<int> group, group2;  // group2: layer_ring's ring part (N + ring), else empty
  std::size_t dims = 0;            // unknowns of the SVM (before the towards-uniform feature)
};

WeightGroups weight_groups(const GarmentCodeLayout& l, WeightTying tying) {
  WeightGroups g;
  if (tying == WeightTying::per_bit) {
    g.dims = static_cast<std::size_t>(l.words()) * 64;
    return g;
  }
  for (int layer = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring) {
      g.group.push_back(tying == WeightTying::cell_column ? layer * l.rings + ring
                        : tying == WeightTying::ring      ? ring
                                                          : layer);
      if (tying == WeightTying::layer_ring) g.group2.push_back(l.layers + ring);
    }
  g.dims = static_cast<std::size_t>(tying == WeightTying::cell_column ? l.layers * l.rings
                                    : tying == WeightTying::layer     ? l.layers
                                    : tying == WeightTying::ring      ? l.rings
                                                                      : l.layers + l.rings);
  return g;
}

double top1(const HammingIndex& db, std::span<const std::int64_t> db_labels, std::span<const std::uint64_t> queries,
            std::span<const std::int64_t> query_labels, HammingMetric metric) {
  const std::size_t nq = query_labels.size();
  std::vector<float> d(nq);
  std::vector<std::int64_t> slot(nq);
  db.search(queries, 1, d, slot, metric);
  int ok = 0;
  for (std::size_t j = 0; j < nq; ++j)
    ok += slot[j] >= 0 && db_labels[static_cast<std::size_t>(slot[j])] == query_labels[j];
  return nq ? static_cast<double>(ok) / static_cast<double>(nq) : 0;
}

// Per calibration query: the XOR features of every database code at its best shift (n × dims) and which codes
// have the query's pose.
struct QueryFeatures {
  std::vector<float> features;        // n × dims
  std::vector<signed char> positive;  // n: 1 relevant (same pose / near), 0 a negative, −1 neither (ignored)
  std::vector<int> plain;             // n: plain distance at the best shift
  std::vector<float> dist;            // n: pose distance of each entry (empty without pose_distances)
  int max_negatives = 0;              // per positive, the hardest negatives kept (0 = all)
};

// s of the towards-uniform feature: its value is s·Σ_j d_j, so a uniform part α·1 of w needs only the feature
// weight u = α/s and costs the regulariser u² = α²/s².
constexpr double kUniformScale = 100;
constexpr std::size_t kMaxFolds = 5;  // cross-validation folds for the choice of C

// Ranking-SVM weights (dims) from the pairs of the queries with use[j]; empty problem → unit weights.
std::vector<double> train_weights(const std::vector<QueryFeatures>& qs, const std::vector<char>& use, std::size_t dims,
                                  const LearnWeightsOptions& o, double C, int* pairs) {
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::Index rows = 0;
  for (std::size_t j = 0; j < qs.size(); ++j) {
    if (!use[j]) continue;
    const QueryFeatures& q = qs[j];
    const std::size_t n = q.positive.size();
    const bool graded = o.graded_margin > 0 && !q.dist.empty();
    std::vector<std::size_t> positives, all_negatives;
    for (std::size_t i = 0; i < n; ++i) {
      if (graded ? q.dist[i] <= o.relevant_radius : q.positive[i] == 1) positives.push_back(i);
      if (graded || q.positive[i] == 0) all_negatives.push_back(i);
    }
    // The hardest negatives first (smallest plain distance), so that max_negatives keeps those.
    std::stable_sort(all_negatives.begin(), all_negatives.end(),
                     [&](std::size_t a, std::size_t b) { return q.plain[a] < q.plain[b]; });
    for (const std::size_t i : positives) {
      const float* fi = q.features.data() + i * dims;
      std::size_t used = 0;
      for (const std::size_t k : all_negatives) {
        if (graded && !(q.dist[k] >= q.dist[i] + o.graded_margin)) continue;
        if (q.max_negatives > 0 && used >= static_cast<std::size_t>(q.max_negatives)) break;
        ++used;
        // The negative must be farther than the positive: d = (x̂_k ⊕ q) − (x̂_i ⊕ q), wᵀd > 0.
        const float* fk = q.features.data() + k * dims;
        for (std::size_t d = 0; d < dims; ++d) {
          const double v = static_cast<double>(fk[d]) - fi[d];
          if (v != 0) entries.emplace_back(rows, static_cast<Eigen::Index>(d), v);
        }
        ++rows;
      }
    }
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> differences(rows, static_cast<Eigen::Index>(dims));
  differences.setFromTriplets(entries.begin(), entries.end());
  if (pairs) *pairs = 0;
  if (entries.empty()) return std::vector<double>(dims, 1.0);
  RankSvmOptions ro;
  ro.C = C;
  ro.eps = o.eps;
  ro.uniform_scale = o.toward_uniform ? kUniformScale : 0.0;
  RankSvmModel m = train_rank_svm(differences, ro);
  if (pairs) *pairs = m.pairs;
  return std::move(m.w);
}

// Rank (1 = first) of the best database code of the query's pose under weights wd, and the pose distance of the
// nearest code (first in slot order on ties, as the index's search; 0 without pose distances).
struct HeldOutScore {
  double rank = 0, error = 0;
};

HeldOutScore held_out_score(const QueryFeatures& q, const std::vector<double>& wd, std::size_t dims) {
  const std::size_t n = q.positive.size();
  std::vector<double> d(n, 0.0);
  double best_positive = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    const float* f = q.features.data() + i * dims;
    double v = 0;
    for (std::size_t k = 0; k < dims; ++k) v += std::max(wd[k], 0.0) * f[k];  // the clipped weights, as used
    d[i] = v;
    if (q.positive[i] == 1) best_positive = std::min(best_positive, v);
  }
  int rank = 1;
  for (std::size_t i = 0; i < n; ++i) rank += q.positive[i] == 0 && d[i] < best_positive;
  HeldOutScore score;
  score.rank = rank;
  if (!q.dist.empty()) score.error = q.dist[static_cast<std::size_t>(std::min_element(d.begin(), d.end()) - d.begin())];
  return score;
}

}  // namespace

LearnedWeights learn_hamming_weights(const HammingIndex& database, std::span<const std::int64_t> database_labels,
                                     std::span<const std::uint64_t> queries, std::span<const std::int64_t> query_labels,
                                     const LearnWeightsOptions& options, std::span<const float> pose_distances) {
  const GarmentCodeLayout& l = database.layout();
  const std::size_t w = static_cast<std::size_t>(l.words()), n = static_cast<std::size_t>(database.ntotal());
  if (database_labels.size() != n)
    throw Error("learn weights: " + std::to_string(database_labels.size()) + " labels for " + std::to_string(n) +
                " database codes");
  if (queries.size() != query_labels.size() * w)
    throw Error("learn weights: the calibration codes do not match the number of calibration labels");
  if (n == 0 || query_labels.empty())
    throw Error("learn weights: the database and the calibration set must be non-empty");
  if (!(options.C > 0) || !(options.eps > 0)) throw Error("learn weights: C and eps must be positive");
  for (const double c : options.c_grid)
    if (!(c > 0)) throw Error("learn weights: every C of the grid must be positive");

  if (!pose_distances.empty() && pose_distances.size() != query_labels.size() * n)
    throw Error("learn weights: pose_distances must hold queries × database = " +
                std::to_string(query_labels.size() * n) + " values");
  if (!pose_distances.empty() && !(options.relevant_radius > 0))
    throw Error("learn weights: pose distances need a positive relevant_radius");
  if (options.criterion == CvCriterion::geodesic && pose_distances.empty())
    throw Error("learn weights: the geodesic cross-validation criterion needs pose distances");
  // A search index over the database with ids = slots, for the top-1 figures.
  HammingIndex slots(l);
  {
    std::vector<std::int64_t> ids(n);
    std::iota(ids.begin(), ids.end(), 0);
    slots.add(database.codes(), ids);
  }

  // Per query and database code: the best plain shift, its distance, and relevance (shared by every tying). The
  // calibration queries come first (nr of them), then, with database_queries, one per database entry.
  const std::size_t nr = query_labels.size(), nq = nr + (options.database_queries ? n : 0);
  const std::span<const std::uint64_t> db_codes(database.codes());
  auto query_code = [&](std::size_t j) {
    return j < nr ? queries.subspan(j * w, w) : db_codes.subspan((j - nr) * w, w);
  };
  std::vector<QueryFeatures> base(nq);
  std::vector<std::vector<int>> best_shift(nq, std::vector<int>(n));
  std::vector<int> all_shifts(static_cast<std::size_t>(l.sectors));
  // Negatives of the relevance sets (and of the ranks reported with graded pairs): beyond `far`.
  const double far = options.negative_radius > 0 ? options.negative_radius
                     : options.graded_margin > 0 ? options.relevant_radius + options.graded_margin
                                                 : 2 * options.relevant_radius;
  for (std::size_t j = 0; j < nq; ++j) {
    const GarmentCode q2 = double_code(query_code(j));
    QueryFeatures& qf = base[j];
    qf.positive.resize(n);
    qf.plain.resize(n);
    qf.max_negatives = j < nr ? options.max_negatives : options.database_negatives;
    for (std::size_t i = 0; i < n; ++i) {
      hamming_all_shifts(database.codes().data() + i * w, q2.data(), l, all_shifts.data());
      const auto best = std::min_element(all_shifts.begin(), all_shifts.end());
      qf.plain[i] = *best;
      best_shift[j][i] = static_cast<int>(best - all_shifts.begin());
    }
    if (j >= nr) {  // a database entry: its own slot is neither, its pose's other entries are the positives
      const std::size_t self = j - nr;
      for (std::size_t i = 0; i < n; ++i)
        qf.positive[i] = i == self ? -1 : database_labels[i] == database_labels[self] ? 1 : 0;
      continue;  // a pose with one entry has no positive: its query adds no pair
    }
    if (!pose_distances.empty())
      qf.dist.assign(pose_distances.begin() + static_cast<std::ptrdiff_t>(j * n),
                     pose_distances.begin() + static_cast<std::ptrdiff_t>((j + 1) * n));
    for (std::size_t i = 0; i < n; ++i) {
      qf.positive[i] = database_labels[i] == query_labels[j];
      if (!qf.dist.empty()) {  // relevance by distance: near = positive, far = negative, between = ignored
        const float dist = qf.dist[i];
        qf.positive[i] = qf.positive[i] || dist <= options.relevant_radius ? 1 : dist > far ? 0 : -1;
      }
    }
    const auto positives = std::count(qf.positive.begin(), qf.positive.end(), 1);
    const auto negatives = std::count(qf.positive.begin(), qf.positive.end(), 0);
    if (positives == 0)
      throw Error("learn weights: calibration query " + std::to_string(j) + " has pose " +
                  std::to_string(query_labels[j]) + ", which no database code has");
    if (negatives == 0 && !(options.graded_margin > 0 && !qf.dist.empty()))  // graded: pairs need no negative set
      throw Error("learn weights: every database code has the pose of calibration query " + std::to_string(j) +
                  "; nothing to rank against");
  }
  // The XOR features of every database code at its best shift, for one tying.
  auto features_for = [&](const WeightGroups& g) {
    std::vector<QueryFeatures> qs = base;
    std::vector<float> f(g.dims);
    std::vector<int> columns(static_cast<std::size_t>(l.bits_per_sector()));
    for (std::size_t j = 0; j < nq; ++j) {
      const std::span<const std::uint64_t> q = query_code(j);
      qs[j].features.resize(n * g.dims);
      for (std::size_t i = 0; i < n; ++i) {
        xor_features(database.codes().data() + i * w, q, l, best_shift[j][i], g.group, g.group2, columns, f);
        std::copy(f.begin(), f.end(), qs[j].features.begin() + static_cast<std::ptrdiff_t>(i * g.dims));
      }
    }
    return qs;
  };

  LearnedWeights result;
  result.top1_plain = top1(slots, database_labels, queries, query_labels, HammingMetric::plain);
  result.C = options.C;
  result.tying = options.tying;
  const bool geodesic = options.criterion == CvCriterion::geodesic;
  {  // Unit weights: every tying's features sum to (a multiple of) the plain distance, so one tying serves.
    const WeightGroups g = weight_groups(l, WeightTying::layer);
    const std::vector<QueryFeatures> qs = features_for(g);
    const std::vector<double> unit(g.dims, 1.0);
    for (std::size_t j = 0; j < nr; ++j) {
      const HeldOutScore sc = held_out_score(qs[j], unit, g.dims);
      result.cv_rank_plain += sc.rank / static_cast<double>(nr);
      result.cv_error_plain += sc.error / static_cast<double>(nr);
    }
  }
  std::vector<WeightTying> tyings = options.tying_grid;
  if (tyings.empty()) tyings.push_back(options.tying);
  if (!options.c_grid.empty() && nr >= 2) {
    // Strictly better beyond rounding: equal ranks summed in another order differ in the last bits (measured: a
    // per-layer setting "beat" unit weights at 2.2 vs 2.2).
    auto better = [](double a, double b) { return a < b - 1e-9 * std::max(1.0, std::abs(a)); };
    double best = std::numeric_limits<double>::infinity();
    for (const WeightTying tying : tyings) {
      const WeightGroups g = weight_groups(l, tying);
      const std::vector<QueryFeatures> qs = features_for(g);
      std::vector<double> ranks;
      // Calibration query j is held out in fold j mod folds (leave-one-out up to kMaxFolds queries; database queries
      // always train). Every (C, fold) is trained on its own thread; the held-out scores are then summed in
      // (C, fold, query) order, as one thread would.
      const std::size_t folds = std::min(nr, kMaxFolds);
      const std::size_t runs = options.c_grid.size() * folds;
      std::vector<std::vector<HeldOutScore>> held_out(runs);
      tbb::parallel_for(std::size_t{0}, runs, std::size_t{1}, [&](std::size_t t) {
        const std::size_t fold = t % folds;
        std::vector<char> use(nq, 1);
        for (std::size_t j = fold; j < nr; j += folds) use[j] = 0;
        const std::vector<double> wf = train_weights(qs, use, g.dims, options, options.c_grid[t / folds], nullptr);
        for (std::size_t j = fold; j < nr; j += folds) held_out[t].push_back(held_out_score(qs[j], wf, g.dims));
      });
      for (std::size_t ci = 0; ci < options.c_grid.size(); ++ci) {
        const double c = options.c_grid[ci];
        CvSetting st{tying, c, 0, 0};
        for (std::size_t fold = 0; fold < folds; ++fold)
          for (const HeldOutScore& sc : held_out[ci * folds + fold]) {
            st.rank += sc.rank / static_cast<double>(nr);
            st.error += sc.error / static_cast<double>(nr);
          }
        result.cv_settings.push_back(st);
        ranks.push_back(st.rank);
        const double score = geodesic ? st.error : st.rank;
        if (better(score, best)) {  // ties keep the earlier setting (the smaller C, the grid's first tying)
          best = score;
          result.C = c;
          result.tying = tying;
          result.cv_rank_weighted = st.rank;
          result.cv_error_weighted = st.error;
        }
      }
      if (result.tying == tying) result.cv_rank_per_c = ranks;
    }
    const double plain = geodesic ? result.cv_error_plain : result.cv_rank_plain;
    result.kept_unit = options.keep_unit_unless_better && !better(best, plain);
  }
  const WeightGroups g = weight_groups(l, result.tying);
  const std::size_t dims = g.dims;
  const bool tie = result.tying != WeightTying::per_bit;
  std::vector<double> wd =
      train_weights(features_for(g), std::vector<char>(nq, 1), dims, options, result.C, &result.pairs);
  if (result.kept_unit) std::fill(wd.begin(), wd.end(), 1.0);  // no setting beat the plain distance held out

  for (double& v : wd)
    if (v < 0) {
      v = 0;
      ++result.clipped;
    }
  if (!(std::accumulate(wd.begin(), wd.end(), 0.0) > 0)) {
    std::fill(wd.begin(), wd.end(), 1.0);
    result.fallback = true;
  }
  // Expand to the per-bit layout, then scale to mean 1 over the code's meaningful bits (padding bits stay 0).
  result.weights.assign(w * 64, 0.0f);
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring) {
        const std::size_t idx = l.weight_index(layer, ring, s);
        const std::size_t cell = static_cast<std::size_t>(layer * l.rings + ring);
        double v = tie ? wd[static_cast<std::size_t>(g.group[cell])] : wd[idx];
        if (!g.group2.empty()) v += wd[static_cast<std::size_t>(g.group2[cell])];
        result.weights[idx] = static_cast<float>(v);
      }
  double s2 = 0;
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring) s2 += result.weights[l.weight_index(layer, ring, s)];
  if (!(s2 > 0)) {  // per-bit weights whose positive part lies on padding bits only
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring) result.weights[l.weight_index(layer, ring, s)] = 1.0f;
    result.fallback = true;
    s2 = l.bits();
  }
  for (float& v : result.weights) v = static_cast<float>(v * l.bits() / s2);
  slots.set_weights(result.weights);
  result.top1_weighted = top1(slots, database_labels, queries, query_labels, HammingMetric::weighted);
  return result;
}

const char* weight_tying_name(WeightTying tying) {
  switch (tying) {
    case WeightTying::per_bit:
      return "per_bit";
    case WeightTying::cell_column:
      return "cell_column";
    case WeightTying::layer:
      return "layer";
    case WeightTying::ring:
      return "ring";
    case WeightTying::layer_ring:
      return "layer_ring";
  }
  return "?";
}

WeightTying parse_weight_tying(const std::string& name) {
  for (const WeightTying t :
       {WeightTying::per_bit, WeightTying::cell_column, WeightTying::layer, WeightTying::ring, WeightTying::layer_ring})
    if (name == weight_tying_name(t)) return t;
  throw Error("unknown weight tying '" + name + "' (per_bit, cell_column, layer, ring, layer_ring)");
}

}  // namespace mrf3d

#include "mrf3d/garment/learn_hamming_weights.h"

#include <linear.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

void quiet(const char*) {}

// Bits of (R_s a ⊕ b) as a dense count vector of length dims: per bit (group empty), or summed per group of the
// cell columns (group[layer·R + ring], the same for every sector).
void xor_features(const std::uint64_t* a, std::span<const std::uint64_t> b, const GarmentCodeLayout& l, int shift,
                  const std::vector<int>& group, std::vector<float>& out) {
  const int words = l.words(), wps = l.words_per_sector(), off = shift * wps, per_sector = l.bits_per_sector();
  std::fill(out.begin(), out.end(), 0.0f);
  for (int w = 0; w < words; ++w) {
    std::uint64_t x = a[(w - off + words) % words] ^ b[static_cast<std::size_t>(w)];
    while (x) {
      const int bit = std::countr_zero(x);
      x &= x - 1;
      const int in_sector = (w % wps) * 64 + bit;  // layer·R + ring
      if (in_sector >= per_sector) continue;
      out[group.empty() ? static_cast<std::size_t>(w) * 64 + bit
                        : static_cast<std::size_t>(group[static_cast<std::size_t>(in_sector)])] += 1.0f;
    }
  }
}

// The weight group of each cell column (layer·R + ring) for a tying; empty for one weight per bit.
std::vector<int> weight_groups(const GarmentCodeLayout& l, WeightTying tying, std::size_t* dims) {
  std::vector<int> g;
  if (tying == WeightTying::per_bit) {
    *dims = static_cast<std::size_t>(l.words()) * 64;
    return g;
  }
  for (int layer = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring)
      g.push_back(tying == WeightTying::cell_column ? layer * l.rings + ring
                  : tying == WeightTying::layer     ? layer
                                                    : ring);
  *dims = static_cast<std::size_t>(tying == WeightTying::cell_column ? l.layers * l.rings
                                   : tying == WeightTying::layer     ? l.layers
                                                                     : l.rings);
  return g;
}

struct ModelDeleter {
  void operator()(model* m) const { free_and_destroy_model(&m); }
};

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
};

// s of the towards-uniform feature: its value is s·Σ_j d_j, so a uniform part α·1 of w needs only the feature
// weight u = α/s and costs the regulariser u² = α²/s².
constexpr double kUniformScale = 100;
constexpr std::size_t kMaxFolds = 5;  // cross-validation folds for the choice of C

// Ranking-SVM weights (dims) from the pairs of the queries with use[j]; empty problem → unit weights.
std::vector<double> train_weights(const std::vector<QueryFeatures>& qs, const std::vector<char>& use, std::size_t dims,
                                  const LearnWeightsOptions& o, double C, int* pairs) {
  std::vector<std::vector<feature_node>> rows;
  std::vector<double> y;
  const int extra = o.toward_uniform ? 1 : 0;
  for (std::size_t j = 0; j < qs.size(); ++j) {
    if (!use[j]) continue;
    const QueryFeatures& q = qs[j];
    const std::size_t n = q.positive.size();
    std::vector<std::size_t> positives, negatives;
    for (std::size_t i = 0; i < n; ++i)
      if (q.positive[i] >= 0) (q.positive[i] ? positives : negatives).push_back(i);
    if (o.max_negatives > 0 && negatives.size() > static_cast<std::size_t>(o.max_negatives)) {
      std::stable_sort(negatives.begin(), negatives.end(),
                       [&](std::size_t a, std::size_t b) { return q.plain[a] < q.plain[b]; });
      negatives.resize(static_cast<std::size_t>(o.max_negatives));
    }
    for (const std::size_t i : positives) {
      const float* fi = q.features.data() + i * dims;
      for (const std::size_t k : negatives) {
        const float* fk = q.features.data() + k * dims;
        std::vector<feature_node> pos, neg;
        double total = 0;
        for (std::size_t d = 0; d < dims; ++d) {
          const double v = static_cast<double>(fk[d]) - fi[d];
          total += v;
          if (v != 0) {
            pos.push_back({static_cast<int>(d) + 1, v});
            neg.push_back({static_cast<int>(d) + 1, -v});
          }
        }
        if (pos.empty()) continue;  // identical differences: no constraint
        if (extra && total != 0) {
          pos.push_back({static_cast<int>(dims) + 1, total * kUniformScale});
          neg.push_back({static_cast<int>(dims) + 1, -total * kUniformScale});
        }
        pos.push_back({-1, 0});
        neg.push_back({-1, 0});
        rows.push_back(std::move(pos));
        y.push_back(+1);
        rows.push_back(std::move(neg));
        y.push_back(-1);
      }
    }
  }
  if (pairs) *pairs = static_cast<int>(rows.size() / 2);
  std::vector<double> wd(dims, 1.0);
  if (rows.empty()) return wd;
  std::vector<feature_node*> x(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) x[r] = rows[r].data();
  problem prob{};
  prob.l = static_cast<int>(rows.size());
  prob.n = static_cast<int>(dims) + extra;
  prob.y = y.data();
  prob.x = x.data();
  prob.bias = -1;
  parameter param{};
  param.solver_type = L2R_L2LOSS_SVC;
  param.eps = o.eps;
  param.C = C;
  param.nr_weight = 0;
  param.p = 0.1;
  set_print_string_function(quiet);
  if (const char* problem_text = check_parameter(&prob, &param))
    throw Error(std::string("learn weights: liblinear rejects the problem: ") + problem_text);
  std::unique_ptr<model, ModelDeleter> m(train(&prob, &param));
  if (!m) throw Error("learn weights: liblinear training failed");
  int labels[2] = {0, 0};
  get_labels(m.get(), labels);
  const double sign = labels[0] == 1 ? 1.0 : -1.0;
  const double alpha = extra ? sign * m->w[dims] * kUniformScale : 0.0;
  for (std::size_t d = 0; d < dims; ++d) wd[d] = sign * m->w[d] + alpha;
  return wd;
}

// Rank (1 = first) of the best database code of the query's pose under weights wd.
double pose_rank(const QueryFeatures& q, const std::vector<double>& wd, std::size_t dims) {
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
  return rank;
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

  std::size_t dims = 0;
  const std::vector<int> group = weight_groups(l, options.tying, &dims);
  const bool tie = options.tying != WeightTying::per_bit;
  if (!pose_distances.empty() && pose_distances.size() != query_labels.size() * n)
    throw Error("learn weights: pose_distances must hold queries × database = " +
                std::to_string(query_labels.size() * n) + " values");
  if (!pose_distances.empty() && !(options.relevant_radius > 0))
    throw Error("learn weights: pose distances need a positive relevant_radius");
  // A search index over the database with ids = slots, for the top-1 figures.
  HammingIndex slots(l);
  {
    std::vector<std::int64_t> ids(n);
    std::iota(ids.begin(), ids.end(), 0);
    slots.add(database.codes(), ids);
  }

  const std::size_t nq = query_labels.size();
  std::vector<QueryFeatures> qs(nq);
  std::vector<float> f(dims);
  std::vector<int> all_shifts(static_cast<std::size_t>(l.sectors));
  for (std::size_t j = 0; j < nq; ++j) {
    const std::span<const std::uint64_t> q = queries.subspan(j * w, w);
    const GarmentCode q2 = double_code(q);
    QueryFeatures& qf = qs[j];
    qf.features.resize(n * dims);
    qf.positive.resize(n);
    qf.plain.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      hamming_all_shifts(database.codes().data() + i * w, q2.data(), l, all_shifts.data());
      const auto best = std::min_element(all_shifts.begin(), all_shifts.end());
      qf.plain[i] = *best;
      qf.positive[i] = database_labels[i] == query_labels[j];
      if (!pose_distances.empty()) {  // relevance by distance: near = positive, far = negative, between = ignored
        const float dist = pose_distances[j * n + i];
        const double far = options.negative_radius > 0 ? options.negative_radius : 2 * options.relevant_radius;
        qf.positive[i] = qf.positive[i] || dist <= options.relevant_radius ? 1 : dist > far ? 0 : -1;
      }
      xor_features(database.codes().data() + i * w, q, l, static_cast<int>(best - all_shifts.begin()), group, f);
      std::copy(f.begin(), f.end(), qf.features.begin() + static_cast<std::ptrdiff_t>(i * dims));
    }
    const auto positives = std::count(qf.positive.begin(), qf.positive.end(), 1);
    const auto negatives = std::count(qf.positive.begin(), qf.positive.end(), 0);
    if (positives == 0)
      throw Error("learn weights: calibration query " + std::to_string(j) + " has pose " +
                  std::to_string(query_labels[j]) + ", which no database code has");
    if (negatives == 0)
      throw Error("learn weights: every database code has the pose of calibration query " + std::to_string(j) +
                  "; nothing to rank against");
  }

  LearnedWeights result;
  result.top1_plain = top1(slots, database_labels, queries, query_labels, HammingMetric::plain);
  result.C = options.C;
  const std::vector<double> unit(dims, 1.0);
  for (const QueryFeatures& q : qs) result.cv_rank_plain += pose_rank(q, unit, dims) / static_cast<double>(nq);
  if (!options.c_grid.empty() && nq >= 2) {
    double best = std::numeric_limits<double>::infinity();
    for (const double c : options.c_grid) {
      // Query j is held out in fold j mod folds (leave-one-out up to kMaxFolds queries).
      const std::size_t folds = std::min(nq, kMaxFolds);
      double rank = 0;
      for (std::size_t fold = 0; fold < folds; ++fold) {
        std::vector<char> use(nq, 1);
        for (std::size_t j = fold; j < nq; j += folds) use[j] = 0;
        const std::vector<double> wf = train_weights(qs, use, dims, options, c, nullptr);
        for (std::size_t j = fold; j < nq; j += folds) rank += pose_rank(qs[j], wf, dims) / static_cast<double>(nq);
      }
      result.cv_rank_per_c.push_back(rank);
      if (rank < best) {  // strict: ties keep the smaller C (the grid's order)
        best = rank;
        result.C = c;
      }
    }
    result.cv_rank_weighted = best;
    result.kept_unit = options.keep_unit_unless_better && !(best < result.cv_rank_plain);
  }
  std::vector<double> wd = train_weights(qs, std::vector<char>(nq, 1), dims, options, result.C, &result.pairs);
  if (result.kept_unit) std::fill(wd.begin(), wd.end(), 1.0);  // no C beat the plain distance on held-out queries

  for (double& v : wd)
    if (v < 0) {
      v = 0;
      ++result.clipped;
    }
  double sum = std::accumulate(wd.begin(), wd.end(), 0.0);
  if (!(sum > 0)) {
    std::fill(wd.begin(), wd.end(), 1.0);
    result.fallback = true;
    sum = static_cast<double>(dims);
  }
  // Expand to the per-bit layout and scale to mean 1 over the code's bits.
  result.weights.assign(w * 64, 0.0f);
  const double scale = static_cast<double>(dims) / sum;
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring) {
        const std::size_t idx = l.weight_index(layer, ring, s);
        const std::size_t src =
            tie ? static_cast<std::size_t>(group[static_cast<std::size_t>(layer * l.rings + ring)]) : idx;
        result.weights[idx] = static_cast<float>(wd[src] * scale);
      }
  if (!tie) {  // mean over meaningful bits (padding weights are 0 in wd's sum only if never set)
    double s2 = 0;
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring) s2 += result.weights[l.weight_index(layer, ring, s)];
    if (s2 > 0)
      for (float& v : result.weights) v = static_cast<float>(v * l.bits() / s2);
  }
  slots.set_weights(result.weights);
  result.top1_weighted = top1(slots, database_labels, queries, query_labels, HammingMetric::weighted);
  return result;
}

}  // namespace mrf3d

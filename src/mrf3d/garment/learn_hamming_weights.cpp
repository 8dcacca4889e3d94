#include "mrf3d/garment/learn_hamming_weights.h"

#include <linear.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <memory>
#include <numeric>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

void quiet(const char*) {}

// Bits of (R_s a ⊕ b) as a dense 0/1 vector of length dims: per bit, or summed over sectors when tied.
void xor_features(const std::uint64_t* a, std::span<const std::uint64_t> b, const GarmentCodeLayout& l, int shift,
                  bool tie, std::vector<float>& out) {
  const int words = l.words(), wps = l.words_per_sector(), off = shift * wps, per_sector = l.bits_per_sector();
  std::fill(out.begin(), out.end(), 0.0f);
  for (int w = 0; w < words; ++w) {
    std::uint64_t x = a[(w - off + words) % words] ^ b[static_cast<std::size_t>(w)];
    while (x) {
      const int bit = std::countr_zero(x);
      x &= x - 1;
      const int in_sector = (w % wps) * 64 + bit;  // layer·R + ring
      if (in_sector >= per_sector) continue;
      out[tie ? static_cast<std::size_t>(in_sector) : static_cast<std::size_t>(w) * 64 + bit] += 1.0f;
    }
  }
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

}  // namespace

LearnedWeights learn_hamming_weights(const HammingIndex& database, std::span<const std::int64_t> database_labels,
                                     std::span<const std::uint64_t> queries, std::span<const std::int64_t> query_labels,
                                     const LearnWeightsOptions& options) {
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

  const bool tie = options.tie_sectors;
  const std::size_t dims = tie ? static_cast<std::size_t>(l.bits_per_sector()) : w * 64;
  // A search index over the database with ids = slots, for the top-1 figures.
  HammingIndex slots(l);
  {
    std::vector<std::int64_t> ids(n);
    std::iota(ids.begin(), ids.end(), 0);
    slots.add(database.codes(), ids);
  }

  std::vector<std::vector<feature_node>> rows;
  std::vector<double> y;
  std::vector<float> fi(dims), fk(dims);
  std::vector<int> shift(n), plain(n), all_shifts(static_cast<std::size_t>(l.sectors));
  for (std::size_t j = 0; j < query_labels.size(); ++j) {
    const std::span<const std::uint64_t> q = queries.subspan(j * w, w);
    const GarmentCode q2 = double_code(q);
    std::vector<std::size_t> positives, negatives;
    for (std::size_t i = 0; i < n; ++i) {
      hamming_all_shifts(database.codes().data() + i * w, q2.data(), l, all_shifts.data());
      const auto best = std::min_element(all_shifts.begin(), all_shifts.end());
      shift[i] = static_cast<int>(best - all_shifts.begin());
      plain[i] = *best;
      (database_labels[i] == query_labels[j] ? positives : negatives).push_back(i);
    }
    if (positives.empty())
      throw Error("learn weights: calibration query " + std::to_string(j) + " has pose " +
                  std::to_string(query_labels[j]) + ", which no database code has");
    if (negatives.empty())
      throw Error("learn weights: every database code has the pose of calibration query " + std::to_string(j) +
                  "; nothing to rank against");
    if (options.max_negatives > 0 && negatives.size() > static_cast<std::size_t>(options.max_negatives)) {
      std::stable_sort(negatives.begin(), negatives.end(),
                       [&](std::size_t a, std::size_t b) { return plain[a] < plain[b]; });
      negatives.resize(static_cast<std::size_t>(options.max_negatives));
    }
    for (const std::size_t i : positives) {
      xor_features(database.codes().data() + i * w, q, l, shift[i], tie, fi);
      for (const std::size_t k : negatives) {
        xor_features(database.codes().data() + k * w, q, l, shift[k], tie, fk);
        std::vector<feature_node> pos, neg;
        for (std::size_t d = 0; d < dims; ++d) {
          const double v = static_cast<double>(fk[d]) - fi[d];
          if (v != 0) {
            pos.push_back({static_cast<int>(d) + 1, v});
            neg.push_back({static_cast<int>(d) + 1, -v});
          }
        }
        if (pos.empty()) continue;  // identical differences: no constraint
        pos.push_back({-1, 0});
        neg.push_back({-1, 0});
        rows.push_back(std::move(pos));
        y.push_back(+1);
        rows.push_back(std::move(neg));
        y.push_back(-1);
      }
    }
  }

  LearnedWeights result;
  result.pairs = static_cast<int>(rows.size() / 2);
  result.top1_plain = top1(slots, database_labels, queries, query_labels, HammingMetric::plain);
  std::vector<double> wd(dims, 1.0);
  if (!rows.empty()) {
    std::vector<feature_node*> x(rows.size());
    for (std::size_t r = 0; r < rows.size(); ++r) x[r] = rows[r].data();
    problem prob{};
    prob.l = static_cast<int>(rows.size());
    prob.n = static_cast<int>(dims);
    prob.y = y.data();
    prob.x = x.data();
    prob.bias = -1;
    parameter param{};
    param.solver_type = L2R_L2LOSS_SVC;
    param.eps = options.eps;
    param.C = options.C;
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
    for (std::size_t d = 0; d < dims; ++d) wd[d] = sign * m->w[d];
  }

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
        const std::size_t src = tie ? static_cast<std::size_t>(layer * l.rings + ring) : idx;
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

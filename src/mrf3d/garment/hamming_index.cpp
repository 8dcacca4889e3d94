#include "mrf3d/garment/hamming_index.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// The plain search's shift ladder runs when the byte bound of a code's most promising shift is at least this share
// of the cutoff; below it (random-like codes, bounds far under the cutoff) the Φ-shift kernel is cheaper.
constexpr double kLadderRatio = 0.5;
// The same test first on the profile bound (already at hand), before any per-shift bound is computed: random codes
// then lose ~5 % to pruning instead of ~25 % (measured, 5 000 random codes).
constexpr float kProfileRatio = 0.5f;

struct Hit {
  float distance;     // plain or weighted
  std::int64_t slot;  // position in the index (insertion order)
  int shift;          // ŝ
  bool operator<(const Hit& o) const { return distance < o.distance || (distance == o.distance && slot < o.slot); }
};

// Keeps the k best hits seen (a max-heap on (distance, slot)).
class TopK {
 public:
  explicit TopK(int k) : k_(static_cast<std::size_t>(k)) { heap_.reserve(k_ + 1); }
  float worst() const { return heap_.size() < k_ ? std::numeric_limits<float>::infinity() : heap_.front().distance; }
  // Slot of the k-th best hit (meaningful once the heap is full).
  std::int64_t worst_slot() const {
    return heap_.size() < k_ ? std::numeric_limits<std::int64_t>::max() : heap_.front().slot;
  }
  void push(const Hit& h) {
    if (heap_.size() < k_) {
      heap_.push_back(h);
      std::push_heap(heap_.begin(), heap_.end());
    } else if (h < heap_.front()) {
      std::pop_heap(heap_.begin(), heap_.end());
      heap_.back() = h;
      std::push_heap(heap_.begin(), heap_.end());
    }
  }
  std::vector<Hit>& hits() { return heap_; }

 private:
  std::size_t k_;
  std::vector<Hit> heap_;
};

}  // namespace

HammingIndex::HammingIndex(const GarmentCodeLayout& layout) : layout_(layout) { validate_layout(layout_); }

void HammingIndex::add(std::span<const std::uint64_t> codes, std::span<const std::int64_t> ids) {
  const std::size_t w = static_cast<std::size_t>(words());
  if (codes.size() != ids.size() * w)
    throw Error("HammingIndex::add: " + std::to_string(codes.size()) + " words for " + std::to_string(ids.size()) +
                " ids; expected " + std::to_string(ids.size() * w));
  codes_.insert(codes_.end(), codes.begin(), codes.end());
  ids_.insert(ids_.end(), ids.begin(), ids.end());
  append_profiles(ids.size());
}

bool HammingIndex::profiles_usable() const noexcept { return layout_.sectors <= 255; }

void HammingIndex::append_profiles(std::size_t added) {
  if (!profiles_usable()) return;
  const std::size_t w = static_cast<std::size_t>(words()), p = static_cast<std::size_t>(layout_.bits_per_sector());
  const std::size_t first = ids_.size() - added;
  word_counts_.resize(ids_.size() * w);
  byte_counts_.resize(ids_.size() * w * 8);
  for (std::size_t i = first; i < ids_.size(); ++i) {
    word_popcounts(codes_.data() + i * w, static_cast<int>(w), word_counts_.data() + i * w);
    byte_popcounts(codes_.data() + i * w, static_cast<int>(w), byte_counts_.data() + i * w * 8);
  }
  profiles_.resize(ids_.size() * p);
  for (std::size_t i = first; i < ids_.size(); ++i)
    sector_count_profile(codes_.data() + i * w, layout_, profiles_.data() + i * p);
}

void HammingIndex::set_weights(std::vector<float> weights) {
  if (!weights.empty()) {
    if (weights.size() != static_cast<std::size_t>(words()) * 64)
      throw Error("HammingIndex::set_weights: " + std::to_string(weights.size()) + " weights, the layout needs " +
                  std::to_string(words() * 64));
    for (const float v : weights)
      if (!(v >= 0) || !std::isfinite(v)) throw Error("HammingIndex::set_weights: weights must be finite and >= 0");
  }
  weights_ = std::move(weights);
  // Per cell column j, the smallest weight over the sectors, quantised down to 7 bits: scale·Σ_j wq_j·|pa_j − pb_j|
  // ≤ Σ_j min_φ w_φj · |pa_j − pb_j| ≤ eq. 4.4 at any shift.
  quantised_min_weights_.clear();
  weight_bound_scale_ = 0;
  if (!weights_.empty()) {
    const int p = layout_.bits_per_sector(), wps = layout_.words_per_sector();
    std::vector<float> wmin(static_cast<std::size_t>(p), std::numeric_limits<float>::infinity());
    for (int sector = 0; sector < layout_.sectors; ++sector)
      for (int j = 0; j < p; ++j)
        wmin[static_cast<std::size_t>(j)] =
            std::min(wmin[static_cast<std::size_t>(j)],
                     weights_[static_cast<std::size_t>(sector) * wps * 64 + static_cast<std::size_t>(j)]);
    const float top = *std::max_element(wmin.begin(), wmin.end());
    quantised_min_weights_.assign(static_cast<std::size_t>(p), 0);
    if (top > 0) {
      weight_bound_scale_ = top / 127.0f;
      for (int j = 0; j < p; ++j)
        quantised_min_weights_[static_cast<std::size_t>(j)] = static_cast<std::uint8_t>(
            std::clamp(std::floor(wmin[static_cast<std::size_t>(j)] / weight_bound_scale_), 0.0f, 127.0f));
    }
  }
}

void HammingIndex::search(std::span<const std::uint64_t> queries, int k, std::span<float> distances,
                          std::span<std::int64_t> labels, HammingMetric metric, std::span<int> shifts,
                          HammingSearchStats* stats) const {
  const std::size_t w = static_cast<std::size_t>(words());
  if (k < 1) throw Error("HammingIndex::search: k must be at least 1");
  if (queries.size() % w != 0)
    throw Error("HammingIndex::search: the queries are not a whole number of " + std::to_string(w) + "-word codes");
  const std::size_t nq = queries.size() / w, kk = static_cast<std::size_t>(k);
  if (distances.size() != nq * kk || labels.size() != nq * kk || (!shifts.empty() && shifts.size() != nq * kk))
    throw Error("HammingIndex::search: output arrays must hold queries × k = " + std::to_string(nq * kk) + " values");
  if (metric == HammingMetric::weighted && weights_.empty())
    throw Error("HammingIndex::search: the weighted metric needs weights (learn them first)");
  const std::int64_t n = ntotal();
  const std::int64_t block = 2048;
  const std::int64_t blocks = (n + block - 1) / block;
  const int sectors = layout_.sectors;
  const bool prune = pruning_ && profiles_usable();
  const bool weighted = metric == HammingMetric::weighted;
  const int np = layout_.bits_per_sector();
  std::vector<std::uint8_t> qp(static_cast<std::size_t>(np));
  const int wps = layout_.words_per_sector(), iw = static_cast<int>(w);
  std::vector<std::uint8_t> qwc2(2 * w), qbc2(16 * w);  // the query's word and byte popcounts, written twice
  GarmentCode q2(2 * w);
  std::vector<std::vector<Hit>> partial(static_cast<std::size_t>(blocks));
  std::atomic<std::int64_t> exact{0}, shifts_done{0};
  for (std::size_t q = 0; q < nq; ++q) {
    const std::span<const std::uint64_t> query = queries.subspan(q * w, w);
    std::copy(query.begin(), query.end(), q2.begin());
    std::copy(query.begin(), query.end(), q2.begin() + static_cast<std::ptrdiff_t>(w));
    if (prune) {
      sector_count_profile(query.data(), layout_, qp.data());
      word_popcounts(query.data(), iw, qwc2.data());
      std::copy(qwc2.begin(), qwc2.begin() + iw, qwc2.begin() + iw);
      byte_popcounts(query.data(), iw, qbc2.data());
      std::copy(qbc2.begin(), qbc2.begin() + 8 * iw, qbc2.begin() + 8 * iw);
    }
    auto run_block = [&](std::int64_t b) {
      TopK top(k);
      std::int64_t computed = 0, shifts_computed = 0;
      const std::int64_t first = b * block, end = std::min(n, (b + 1) * block);
      if (!prune) {  // the plain full scan (the reference the pruned search must equal)
        std::vector<int> d(static_cast<std::size_t>(sectors));
        for (std::int64_t i = first; i < end; ++i) {
          const std::uint64_t* a = codes_.data() + static_cast<std::size_t>(i) * w;
          hamming_all_shifts(a, q2.data(), layout_, d.data());
          const int s = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
          float dist = static_cast<float>(d[static_cast<std::size_t>(s)]);
          if (weighted) dist = weighted_hamming_at_shift(std::span(a, w), query, layout_, s, weights_);
          if (dist <= top.worst()) top.push(Hit{dist, i, s});
        }
        computed = end - first;
      } else {
        // The exact distance of slot i, offered to the heap. Plain metric: through the per-shift count ladder
        // (header) when it pays; weighted: the Φ-shift kernel (ŝ must be exact whatever the cutoff), and the
        // weighted sum stops once it cannot reach the k-th best. (An early-abandoning Φ-shift scan was measured no
        // faster on real codes and slower on far ones.)
        std::vector<int> lbw(static_cast<std::size_t>(sectors)), d(static_cast<std::size_t>(sectors));
        std::vector<float> bound(static_cast<std::size_t>(end - first));  // profile bounds, filled below
        auto score = [&](std::int64_t i) {
          const std::uint64_t* a = codes_.data() + static_cast<std::size_t>(i) * w;
          int best = std::numeric_limits<int>::max(), arg = -1;  // the code's minimum so far and its shift
          auto all_shifts = [&] {
            hamming_all_shifts(a, q2.data(), layout_, d.data());
            arg = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
            best = d[static_cast<std::size_t>(arg)];
            shifts_computed += sectors;
          };
          // The largest plain distance that still admits the code into the heap (the heap changes only after
          // scoring; plain distances are whole numbers, exact as floats); none while the heap is not full.
          const float worst = top.worst();
          const int lim = std::isfinite(worst) ? static_cast<int>(worst) - (i < top.worst_slot() ? 0 : 1)
                                               : std::numeric_limits<int>::max();
          if (weighted || lim == std::numeric_limits<int>::max() ||
              bound[static_cast<std::size_t>(i - first)] < kProfileRatio * static_cast<float>(lim)) {
            all_shifts();
          } else {
            const std::uint8_t* ba = byte_counts_.data() + static_cast<std::size_t>(i) * w * 8;
            count_bounds_all_shifts(word_counts_.data() + static_cast<std::size_t>(i) * w, qwc2.data(), iw, wps,
                                    sectors, lbw.data());
            const int s0 = static_cast<int>(std::min_element(lbw.begin(), lbw.end()) - lbw.begin());
            const int lb0 = lbw[static_cast<std::size_t>(s0)];
            if (lb0 > lim) return;  // no shift admits the code
            const int bb0 = profile_lower_bound(ba, qbc2.data() + 8 * s0 * wps, 8 * iw);
            if (bb0 < kLadderRatio * lim) {
              // Bounds far below the cutoff (random-like codes): the ladder would reject few shifts and cost
              // more than the Φ-shift kernel (measured 1.8× slower on random codes).
              all_shifts();
            } else {
              // Shift s can still change the code's (minimum, smallest shift) only when its bound is below the
              // minimum or equal to it at a smaller shift, and it must be ≤ lim. The smallest word bound first.
              auto consider = [&](int s, int byte_bound) {
                const int cap = std::min(lim, s < arg ? best : best - 1);
                if (lbw[static_cast<std::size_t>(s)] > cap) return;
                if (byte_bound < 0) byte_bound = profile_lower_bound(ba, qbc2.data() + 8 * s * wps, 8 * iw);
                if (byte_bound > cap) return;
                ++shifts_computed;
                const int h = hamming_words(a, q2.data() + static_cast<std::ptrdiff_t>(s) * wps, iw);
                if (h < best || (h == best && s < arg)) {
                  best = h;
                  arg = s;
                }
              };
              consider(s0, bb0);
              // The other shifts whose word bound can pass (≤ min(lim, best): a superset of those consider
              // takes), gathered without a branch per shift.
              const int cap = std::min(lim, best);
              int* const passing = d.data();
              int np = 0;
              for (int s = 0; s < sectors; ++s) {
                passing[np] = s;
                np += (lbw[static_cast<std::size_t>(s)] <= cap) & (s != s0);
              }
              for (int j = 0; j < np; ++j) consider(passing[j], -1);
              if (arg < 0) return;  // no shift admits the code
            }
          }
          ++computed;
          const float dist =
              weighted ? bounded_weighted_hamming_at_shift(a, query.data(), layout_, arg, weights_.data(), worst)
                       : static_cast<float>(best);
          if (dist <= worst) top.push(Hit{dist, i, arg});
        };
        // Bounds of the whole block first; the k codes with the smallest bounds are scored first (a tight k-th best
        // early), then every other code that can still enter, in slot order: a code whose bound exceeds the k-th
        // best cannot enter the heap, and at equality only an earlier slot could. (Scoring the rest in ascending
        // bound order was measured slower: on real shorts codes it scored 28 % of the codes instead of 21 %, and the
        // sort cost more than it saved on garment-like and random databases.)
        for (std::int64_t i = first; i < end; ++i) {
          const std::uint8_t* pa = profiles_.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(np);
          bound[static_cast<std::size_t>(i - first)] =
              weighted ? weight_bound_scale_ *
                             static_cast<float>(
                                 weighted_profile_lower_bound(pa, qp.data(), quantised_min_weights_.data(), np)) *
                             (1.0f - 1e-5f)  // margin for float rounding against the exact sum
                       : static_cast<float>(profile_lower_bound(pa, qp.data(), np));
        }
        auto before = [&](std::int64_t x, std::int64_t y) {
          const float bx = bound[static_cast<std::size_t>(x - first)];
          const float by = bound[static_cast<std::size_t>(y - first)];
          return bx < by || (bx == by && x < y);
        };
        auto cannot_enter = [&](std::int64_t i) {
          const float lb = bound[static_cast<std::size_t>(i - first)], worst = top.worst();
          return lb > worst || (lb == worst && i > top.worst_slot());
        };
        std::vector<std::int64_t> seeds(bound.size());
        std::iota(seeds.begin(), seeds.end(), first);
        const std::size_t nseed = std::min(kk, seeds.size());
        std::partial_sort(seeds.begin(), seeds.begin() + static_cast<std::ptrdiff_t>(nseed), seeds.end(), before);
        seeds.resize(nseed);
        std::vector<char> seeded(bound.size(), 0);
        for (const std::int64_t i : seeds) {
          score(i);
          seeded[static_cast<std::size_t>(i - first)] = 1;
        }
        for (std::int64_t i = first; i < end; ++i)
          if (!seeded[static_cast<std::size_t>(i - first)] && !cannot_enter(i)) score(i);
      }
      exact += computed;
      shifts_done += prune ? shifts_computed : computed * sectors;
      partial[static_cast<std::size_t>(b)] = std::move(top.hits());
    };
    if (blocks == 1)
      run_block(0);  // small databases: no task overhead
    else
      tbb::parallel_for(std::int64_t{0}, blocks, run_block);
    std::vector<Hit> all;
    for (auto& p : partial) all.insert(all.end(), p.begin(), p.end());
    std::sort(all.begin(), all.end());
    for (std::size_t j = 0; j < kk; ++j) {
      const std::size_t o = q * kk + j;
      if (j < all.size()) {
        distances[o] = all[j].distance;
        labels[o] = ids_[static_cast<std::size_t>(all[j].slot)];
        if (!shifts.empty()) shifts[o] = all[j].shift;
      } else {
        distances[o] = std::numeric_limits<float>::infinity();
        labels[o] = -1;
        if (!shifts.empty()) shifts[o] = 0;
      }
    }
  }
  if (stats) {
    stats->scanned = static_cast<std::int64_t>(nq) * n;
    stats->exact = exact.load();
    stats->shifts = shifts_done.load();
  }
}

void HammingIndex::reset() {
  codes_.clear();
  ids_.clear();
  profiles_.clear();
  word_counts_.clear();
  byte_counts_.clear();
}

void HammingIndex::save(const std::filesystem::path& path) const {
  BinaryWriter out;
  out.write_pod<std::int32_t>(layout_.layers);
  out.write_pod<std::int32_t>(layout_.rings);
  out.write_pod<std::int32_t>(layout_.sectors);
  out.write_pod<std::uint64_t>(static_cast<std::uint64_t>(ntotal()));
  out.write_vector<std::uint64_t>(codes_);
  out.write_vector<std::int64_t>(ids_);
  out.write_vector<float>(weights_);
  out.write_string(metadata);
  write_binary_file(path, kFormat, kVersion, out);
}

HammingIndex HammingIndex::load(const std::filesystem::path& path) {
  BinaryReader in = read_binary_file(path, kFormat, kVersion);
  GarmentCodeLayout l;
  l.layers = in.read_pod<std::int32_t>();
  l.rings = in.read_pod<std::int32_t>();
  l.sectors = in.read_pod<std::int32_t>();
  try {
    validate_layout(l);
  } catch (const Error& e) {
    in.fail("layout", e.what());
  }
  HammingIndex index(l);
  const std::uint64_t n = in.read_pod<std::uint64_t>();
  if (n > (in.remaining() / 8) / static_cast<std::uint64_t>(l.words()))
    in.fail("ntotal", std::to_string(n) + " codes cannot fit in the file");
  index.codes_ = in.read_vector<std::uint64_t>(static_cast<std::int64_t>(n * l.words()), "codes");
  index.ids_ = in.read_vector<std::int64_t>(static_cast<std::int64_t>(n), "ids");
  index.append_profiles(index.ids_.size());
  std::vector<float> weights = in.read_vector<float>(-1, "weights");
  try {
    index.set_weights(std::move(weights));
  } catch (const Error& e) {
    in.fail("weights", e.what());
  }
  index.metadata = in.read_string();
  in.expect_end();
  return index;
}

}  // namespace mrf3d

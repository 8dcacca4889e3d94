#include "mrf3d/garment/hamming_index.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <numeric>
#include <string>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/garment/staged_weighted_distance.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// The Φ-shift kernel replaces the shift ladder (plain) or the staged weighted kernel when a code's profile bound is
// below this share of the cutoff (random-like codes: the early outs would reject few codes); measured, 5 000 random
// codes (plain) and 20 000 (weighted: 0.35 measured 24 % slower there, real sweater codes the same).
constexpr float kProfileRatio = 0.5f;
// The ladder hands a code to the Φ-shift kernel when, after its first shift, more shifts than this still need an
// exact distance (flat bounds: random-like codes; measured 6 better than 3 or 16 on real shorts codes).
constexpr int kLadderSingles = 6;
// The staged kernel's word groups, most telling first: word group g holds layers 4g … 4g + 3, and the top layers
// (near the held point) look alike in every pose. Measured offline on the shorts, jeans and sweater database codes
// (each 8th turned and searched among the others): 2, 1, 3, 0 needs 1.64–1.66 groups per code on average before its
// outcome is known (1.51 for the best order of the sweater alone), 0, 1, 2, 3 1.86–2.17.
constexpr int kStageOrder[4] = {2, 1, 3, 0};
// Codes scored before the slot-order pass besides the k with the smallest profile bounds: a tighter k-th best from
// the start. Real codes, plain, batched: 0 → 3 took shorts 58 → 63, jeans 73 → 76, sweater 48–49 → 51–52 M codes/s
// (1, 2, 4, 5 and 7 measured no better, 15 worse).
constexpr std::size_t kExtraSeeds = 3;
// Seed counts (k + kExtraSeeds) up to this are picked by one insertion pass instead of a partial sort.
constexpr std::size_t kInsertionSeeds = 16;

// Queries whose profile bounds are computed together, code-major (each code's profile loaded once for all), and
// queries whose derived forms are held at once.
constexpr std::size_t kQueryBlock = 8;
constexpr std::size_t kQueryChunk = 64;
// …fewer when their per-block hits (queries × blocks × k) would pass this many bytes (large databases, large k):
// the buffers are kept per thread.
constexpr std::size_t kChunkHitBytes = std::size_t{4} << 20;
constexpr std::int64_t kBlock = 2048;  // database codes per task

struct Hit {
  float distance;     // plain or weighted
  std::int64_t slot;  // position in the index (insertion order)
  int shift;          // ŝ
  bool operator<(const Hit& o) const { return distance < o.distance || (distance == o.distance && slot < o.slot); }
};

// Keeps the k best hits seen (a max-heap on (distance, slot)) in a caller's buffer.
class TopK {
 public:
  TopK(std::vector<Hit>& heap, int k) : heap_(heap), k_(static_cast<std::size_t>(k)) { heap_.clear(); }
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

 private:
  std::vector<Hit>& heap_;
  std::size_t k_;
};

// What the bounds need of a chunk of queries (computed once per query, reused by every database block).
struct QueryForms {
  std::vector<std::uint64_t> doubled;         // per query: the code twice (hamming_all_shifts, single shifts)
  std::vector<std::uint64_t> group_major;     // per query: to_group_major_doubled (the staged kernel)
  std::vector<std::uint8_t> profiles;         // per query: sector_count_profile
  std::vector<std::uint8_t> counts;           // per query: shifted_group_word_popcounts (mixed bounds)
  std::vector<StagedWeightedQuery> weighted;  // per query: the staged weighted kernel's form
  std::vector<Hit> hits;                      // per query × block: the block's k best (count in `found`)
  std::vector<int> found;
  std::vector<Hit> merged;  // one query's hits of every block
  bool busy = false;        // in use by a search on this thread (a nested search gets its own)
};

// Per-task buffers of one database block.
struct BlockScratch {
  std::vector<float> bounds;  // kQueryBlock × block: profile bounds, a row per query
  std::vector<std::int64_t> seeds;
  std::vector<int> d, mixed;      // per shift: distances, mixed bounds
  std::vector<int> mixed_groups;  // per shift × word group: the mixed bound's terms
  std::vector<int> groups;        // per word group: profile bounds
  std::vector<Hit> heap;
  bool busy = false;
};

// A thread's buffers of type T, or fresh ones when they are in use (a search nested in a task of another search on
// the same thread).
template <class T>
class Borrowed {
 public:
  Borrowed() {
    thread_local T mine;
    p_ = mine.busy ? (own_ = std::make_unique<T>()).get() : &mine;
    p_->busy = true;
  }
  ~Borrowed() { p_->busy = false; }
  Borrowed(const Borrowed&) = delete;
  Borrowed& operator=(const Borrowed&) = delete;
  T& operator*() const { return *p_; }
  T* operator->() const { return p_; }

 private:
  std::unique_ptr<T> own_;
  T* p_ = nullptr;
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
  profiles_.resize(ids_.size() * p);
  for (std::size_t i = first; i < ids_.size(); ++i)
    sector_count_profile(codes_.data() + i * w, layout_, profiles_.data() + i * p);
  // What the plain search's candidates need: with the staged kernel, a second copy of the codes in its layout (a
  // code's word groups are then two vector loads each: measured 10–13 % faster on real codes than gathering them with
  // shuffles per candidate, at 512 bytes more per code); else the shift ladder's group word popcounts.
  if (staged_shift_kernel(layout_)) {
    codes_group_major_.resize(ids_.size() * w);
    for (std::size_t i = first; i < ids_.size(); ++i)
      to_group_major(codes_.data() + i * w, layout_, codes_group_major_.data() + i * w);
  } else {
    group_counts_.resize(ids_.size() * w);
    for (std::size_t i = first; i < ids_.size(); ++i)
      group_word_popcounts(codes_.data() + i * w, layout_, group_counts_.data() + i * w);
  }
  // The weighted search's staged kernel reads the codes column-major (512 bytes more per code).
  if (staged_weighted_kernel(layout_)) {
    codes_column_major_.resize(ids_.size() * p);
    for (std::size_t i = first; i < ids_.size(); ++i)
      to_column_major(codes_.data() + i * w, layout_, codes_column_major_.data() + i * p);
  }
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
  column_weights_ = tied_column_weights(weights_, layout_);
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
  const std::int64_t blocks = (n + kBlock - 1) / kBlock;
  const int sectors = layout_.sectors;
  const bool prune = pruning_ && profiles_usable();
  const bool weighted = metric == HammingMetric::weighted;
  // The bound rows hold whole-number sums (weighted: in steps of the 7-bit weights, the form the staged weighted
  // kernel takes them in); times this they bound the distances (weighted: with a margin for float rounding against
  // the exact sum).
  const float bound_scale = weighted ? weight_bound_scale_ * (1.0f - 1e-5f) : 1.0f;
  const double lim_factor = weight_bound_scale_ > 0 ? (1 + 1e-9) / (weight_bound_scale_ * (1 - 1e-4)) : 0;
  // Plain pruned search on a machine with the staged kernel: it replaces the shift ladder.
  const StagedShiftKernel staged_kernel = prune && !weighted ? staged_shift_kernel(layout_) : nullptr;
  const bool staged = staged_kernel != nullptr;
  // Weighted pruned search with tied weights on a machine with the staged weighted kernel: it decides, 16 open column
  // pairs at a time, whether a candidate can still reach the k-th best before ŝ and the float sum are computed.
  const StagedWeightedKernel wstaged_kernel = prune && weighted && !column_weights_.empty() && weight_bound_scale_ > 0
                                                  ? staged_weighted_kernel(layout_)
                                                  : nullptr;
  const bool wstaged = wstaged_kernel != nullptr;
  // Eq. 4.4 at shift s: the column kernel when the weights are tied over the sectors (every distance of a search,
  // pruned or not, through the same kernel), else the per-bit sum, abandoned past `cutoff`.
  auto weighted_at_shift = [&](const std::uint64_t* a, const std::uint64_t* query, int s, float cutoff) {
    return column_weights_.empty() ? bounded_weighted_hamming_at_shift(a, query, layout_, s, weights_.data(), cutoff)
                                   : column_weighted_hamming_at_shift(a, query, layout_, s, column_weights_.data());
  };
  const std::size_t np = static_cast<std::size_t>(layout_.bits_per_sector());
  const int wps = layout_.words_per_sector();
  const std::size_t ncounts = static_cast<std::size_t>(sectors) * w;  // shifted group counts per query
  Borrowed<QueryForms> forms;
  std::atomic<std::int64_t> exact{0}, shifts_done{0}, ladders{0};

  // Queries [q0, q0 + nc) against database block b: the block's profile bounds for kQueryBlock queries at a time
  // (code-major), then each query's candidates.
  auto run_block = [&](std::size_t q0, std::size_t nc, std::int64_t b) {
    Borrowed<BlockScratch> scratch;
    BlockScratch& sc = *scratch;
    const std::int64_t first = b * kBlock, end = std::min(n, (b + 1) * kBlock);
    const std::size_t len = static_cast<std::size_t>(end - first);
    sc.d.resize(static_cast<std::size_t>(sectors));
    sc.mixed.resize(static_cast<std::size_t>(sectors));
    sc.groups.resize(static_cast<std::size_t>(wps));
    sc.mixed_groups.resize(static_cast<std::size_t>(sectors * wps));
    std::int64_t computed = 0, shifts_computed = 0, laddered = 0;
    for (std::size_t qb = 0; qb < nc; qb += kQueryBlock) {
      const std::size_t nb = std::min(kQueryBlock, nc - qb);
      if (prune) {
        sc.bounds.resize(kQueryBlock * len);
        const std::uint8_t* qp = forms->profiles.data() + (qb)*np;
        if (weighted)
          weighted_profile_lower_bounds(profiles_.data() + static_cast<std::size_t>(first) * np, len, qp,
                                        static_cast<int>(nb), quantised_min_weights_.data(), static_cast<int>(np), 1.0f,
                                        sc.bounds.data(), len);
        else
          profile_lower_bounds(profiles_.data() + static_cast<std::size_t>(first) * np, len, qp, static_cast<int>(nb),
                               static_cast<int>(np), sc.bounds.data(), len);
      }
      for (std::size_t j = 0; j < nb; ++j) {
        const std::size_t qi = qb + j;  // within the chunk
        const std::uint64_t* query = queries.data() + (q0 + qi) * w;
        const std::uint64_t* q2 = forms->doubled.data() + qi * 2 * w;
        const std::uint8_t* qp = forms->profiles.data() + qi * np;
        const std::uint8_t* qc = forms->counts.data() + qi * ncounts;
        const std::uint64_t* qgm = staged ? forms->group_major.data() + qi * 2 * w : nullptr;
        const StagedWeightedQuery* qw = wstaged ? &forms->weighted[qi] : nullptr;
        float* bound = prune ? sc.bounds.data() + j * len : nullptr;  // this query's row (seeds: NaN once scored)
        TopK top(sc.heap, k);
        if (!prune) {  // the plain full scan (the reference the pruned search must equal)
          for (std::int64_t i = first; i < end; ++i) {
            const std::uint64_t* a = codes_.data() + static_cast<std::size_t>(i) * w;
            hamming_all_shifts(a, q2, layout_, sc.d.data());
            const int s = static_cast<int>(std::min_element(sc.d.begin(), sc.d.end()) - sc.d.begin());
            float dist = static_cast<float>(sc.d[static_cast<std::size_t>(s)]);
            if (weighted) dist = weighted_at_shift(a, query, s, std::numeric_limits<float>::infinity());
            if (dist <= top.worst()) top.push(Hit{dist, i, s});
          }
          computed += end - first;
        } else {
          // The exact distance of slot i, offered to the heap: ŝ and its plain distance through the shift ladder
          // (mixed bounds of every shift, then single shifts in ascending bound order while a bound can still
          // beat the code's minimum so far or, plain metric, the k-th best), or the Φ-shift kernel; weighted:
          // then the weighted sum, stopped once it cannot reach the k-th best. An extra seed (plain) goes through the
          // early-out paths whatever its bound: on garment-like codes it rarely beats the first seed, and the
          // Φ-shift kernel there cost 4 % of the search.
          auto score = [&](std::int64_t i, bool extra_seed) __attribute__((always_inline)) {
            const std::uint64_t* a = codes_.data() + static_cast<std::size_t>(i) * w;
            int best = std::numeric_limits<int>::max(), arg = -1;  // the code's minimum so far and its shift
            auto all_shifts = [&] {
              hamming_all_shifts(a, q2, layout_, sc.d.data());
              arg = static_cast<int>(std::min_element(sc.d.begin(), sc.d.end()) - sc.d.begin());
              best = sc.d[static_cast<std::size_t>(arg)];
              shifts_computed += sectors;
            };
            // The largest plain distance that still admits the code into the heap (the heap changes only after
            // scoring; plain distances are whole numbers, exact as floats).
            const float worst = top.worst();
            // (Bounds far below the cutoff: random-like codes, whose every column is open and which the staged
            // kernel would rarely leave early; they take the Φ-shift kernel and the column sum at once.)
            if (wstaged && std::isfinite(worst) &&
                (extra_seed || bound[static_cast<std::size_t>(i - first)] * bound_scale >= kProfileRatio * worst)) {
              // Q(ŝ) > lim ⇒ scale·Q(ŝ)·(1 − 1e-4) > worst ⇒ the float sum at ŝ (≥ scale·Q(ŝ) less its rounding,
              // relative < 1e-5) > worst: the code cannot enter. (A larger lim is only less pruning, so the product
              // by a reciprocal rounded up will do.)
              const int lim = static_cast<int>(std::min(std::floor(static_cast<double>(worst) * lim_factor), 1e9));
              int q = 0;
              ++laddered;
              wstaged_kernel(codes_column_major_.data() + static_cast<std::size_t>(i) * np, a, q2,
                             profiles_.data() + static_cast<std::size_t>(i) * np, qw,
                             static_cast<int>(bound[static_cast<std::size_t>(i - first)]), lim, &arg, &q, sc.d.data());
              shifts_computed += sectors;
              if (arg < 0) return;
              ++computed;
              const float dist = weighted_at_shift(a, query, arg, worst);
              if (dist <= worst) top.push(Hit{dist, i, arg});
              return;
            }
            if (weighted || !std::isfinite(worst) ||
                (!extra_seed && bound[static_cast<std::size_t>(i - first)] < kProfileRatio * worst)) {
              // Weighted: ŝ must be exact whatever the cutoff, and on real codes the ladder without a cutoff cost
              // more than it saved (measured 43 vs 37 µs a query). Plain: no cutoff yet, or bounds far below it
              // (random-like codes: the ladder would reject few shifts).
              all_shifts();
            } else if (staged) {
              // Word group by word group (the most telling first), out as soon as no shift can reach the k-th best.
              const int lim = static_cast<int>(worst) - (i < top.worst_slot() ? 0 : 1);
              ++laddered;
              best = staged_kernel(codes_group_major_.data() + static_cast<std::size_t>(i) * w, qgm,
                                   profiles_.data() + static_cast<std::size_t>(i) * np, qp, kStageOrder, lim, &arg,
                                   sc.d.data());
              shifts_computed += sectors;  // every shift started (a rejected code's part-way)
              if (arg < 0) return;         // no shift admits the code
            } else {
              const int lim = static_cast<int>(worst) - (i < top.worst_slot() ? 0 : 1);
              ++laddered;
              group_profile_bounds(profiles_.data() + static_cast<std::size_t>(i) * np, qp, layout_, sc.groups.data());
              mixed_count_bounds_all_shifts(group_counts_.data() + static_cast<std::size_t>(i) * w, sc.groups.data(),
                                            qc, layout_, sc.mixed.data(), sc.mixed_groups.data());
              best = bounded_min_shift_distance(a, q2, layout_, sc.mixed.data(), sc.mixed_groups.data(), lim,
                                                kLadderSingles, &arg, &shifts_computed);
              if (arg == -2) all_shifts();
              if (arg < 0) return;  // no shift admits the code
            }
            ++computed;
            const float dist = weighted ? weighted_at_shift(a, query, arg, worst) : static_cast<float>(best);
            if (dist <= worst) top.push(Hit{dist, i, arg});
          };
          // The k + kExtraSeeds codes with the smallest bounds are scored first (a tight k-th best early), then every
          // other code that can still enter, in slot order: a code whose bound exceeds the k-th best cannot enter the
          // heap, and at equality only an earlier slot could. (Scoring the rest in ascending bound order was
          // measured slower: on real shorts codes it scored 28 % of the codes instead of 21 %, and the sort cost
          // more than it saved on garment-like and random databases.)
          auto before = [&](std::int64_t x, std::int64_t y) {
            const float bx = bound[static_cast<std::size_t>(x - first)];
            const float by = bound[static_cast<std::size_t>(y - first)];
            return bx < by || (bx == by && x < y);
          };
          const std::size_t nseed = std::min(kk + kExtraSeeds, len);
          if (nseed <= kInsertionSeeds) {
            // One pass keeping the nseed smallest (bound, slot) in order: slots come in ascending order, so a later
            // code with an equal bound never goes before an earlier one, and most codes cost one comparison with
            // the largest kept bound.
            sc.seeds.clear();
            float largest = std::numeric_limits<float>::infinity();
            for (std::int64_t i = first; i < end; ++i) {
              const float b = bound[static_cast<std::size_t>(i - first)];
              if (sc.seeds.size() == nseed && !(b < largest)) continue;
              if (sc.seeds.size() == nseed) sc.seeds.pop_back();
              std::size_t at = sc.seeds.size();
              sc.seeds.push_back(i);
              for (; at > 0 && b < bound[static_cast<std::size_t>(sc.seeds[at - 1] - first)]; --at)
                sc.seeds[at] = sc.seeds[at - 1];
              sc.seeds[at] = i;
              if (sc.seeds.size() == nseed) largest = bound[static_cast<std::size_t>(sc.seeds.back() - first)];
            }
          } else {
            sc.seeds.resize(len);
            std::iota(sc.seeds.begin(), sc.seeds.end(), first);
            std::partial_sort(sc.seeds.begin(), sc.seeds.begin() + static_cast<std::ptrdiff_t>(nseed), sc.seeds.end(),
                              before);
          }
          for (std::size_t t = 0; t < nseed; ++t) score(sc.seeds[t], t >= kk);
          // The seeds are done: their bounds become NaN, which fails every comparison below (also the heap's +inf
          // while it is not full), so the pass skips them without a flag; the k-th best is re-read only after a code
          // was scored (it only shrinks).
          for (std::size_t t = 0; t < nseed; ++t)
            bound[static_cast<std::size_t>(sc.seeds[t] - first)] = std::numeric_limits<float>::quiet_NaN();
          // Weighted, the rows are compared with the k-th best divided by their scale and rounded up a little (a
          // code that is not skipped is only scored: a tie is settled by the heap), so that the pass has no product.
          auto cut_of = [&](float worst) { return weighted ? worst / bound_scale * (1 + 1e-6f) : worst; };
          float cut = cut_of(top.worst());
          for (std::int64_t i = first; i < end; ++i) {
            const float lb = bound[static_cast<std::size_t>(i - first)];
            if (lb < cut || (lb == cut && i < top.worst_slot())) {
              score(i, false);
              cut = cut_of(top.worst());
            }
          }
        }
        const std::size_t o = (qi * static_cast<std::size_t>(blocks) + static_cast<std::size_t>(b)) * kk;
        std::copy(sc.heap.begin(), sc.heap.end(), forms->hits.begin() + static_cast<std::ptrdiff_t>(o));
        forms->found[qi * static_cast<std::size_t>(blocks) + static_cast<std::size_t>(b)] =
            static_cast<int>(sc.heap.size());
      }
    }
    exact += computed;
    shifts_done += prune ? shifts_computed : computed * sectors;
    ladders += laddered;
  };

  const std::size_t chunk = std::clamp<std::size_t>(
      kChunkHitBytes / (static_cast<std::size_t>(blocks) * kk * sizeof(Hit) + 1), 1, kQueryChunk);
  for (std::size_t q0 = 0; q0 < nq; q0 += chunk) {
    const std::size_t nc = std::min(chunk, nq - q0);
    forms->doubled.resize(nc * 2 * w);
    if (staged) forms->group_major.resize(nc * 2 * w);
    if (wstaged) forms->weighted.resize(nc);
    forms->profiles.resize(nc * np);
    forms->counts.resize(nc * ncounts);
    forms->hits.resize(nc * static_cast<std::size_t>(blocks) * kk);
    forms->found.assign(nc * static_cast<std::size_t>(blocks), 0);
    for (std::size_t qi = 0; qi < nc; ++qi) {
      const std::uint64_t* query = queries.data() + (q0 + qi) * w;
      std::uint64_t* q2 = forms->doubled.data() + qi * 2 * w;
      std::copy(query, query + w, q2);
      std::copy(query, query + w, q2 + w);
      if (prune) {
        sector_count_profile(query, layout_, forms->profiles.data() + qi * np);
        if (!weighted && !staged)  // the ladder's mixed bounds only
          shifted_group_word_popcounts(query, layout_, forms->counts.data() + qi * ncounts);
      }
      if (staged) to_group_major_doubled(query, layout_, forms->group_major.data() + qi * 2 * w);
      if (wstaged)
        prepare_staged_weighted_query(query, layout_, forms->profiles.data() + qi * np, quantised_min_weights_.data(),
                                      &forms->weighted[qi]);
    }
    if (blocks == 1)
      run_block(q0, nc, 0);  // small databases: no task overhead
    else
      tbb::parallel_for(std::int64_t{0}, blocks, [&](std::int64_t b) { run_block(q0, nc, b); });
    for (std::size_t qi = 0; qi < nc; ++qi) {
      std::vector<Hit>& all = forms->merged;
      all.clear();
      for (std::int64_t b = 0; b < blocks; ++b) {
        const std::size_t o = qi * static_cast<std::size_t>(blocks) + static_cast<std::size_t>(b);
        const auto from = forms->hits.begin() + static_cast<std::ptrdiff_t>(o * kk);
        all.insert(all.end(), from, from + forms->found[o]);
      }
      std::sort(all.begin(), all.end());
      for (std::size_t j = 0; j < kk; ++j) {
        const std::size_t o = (q0 + qi) * kk + j;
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
  }
  if (stats) {
    stats->scanned = static_cast<std::int64_t>(nq) * n;
    stats->exact = exact.load();
    stats->shifts = shifts_done.load();
    stats->ladder = ladders.load();
  }
}

void HammingIndex::reset() {
  codes_.clear();
  ids_.clear();
  profiles_.clear();
  group_counts_.clear();
  codes_group_major_.clear();
  codes_column_major_.clear();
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

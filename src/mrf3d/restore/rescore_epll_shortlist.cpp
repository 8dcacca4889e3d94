#include "mrf3d/restore/rescore_epll_shortlist.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstring>
#include <limits>
#include <string>

#include "mrf3d/restore/group_by_component.h"
#include "mrf3d/restore/score_epll_component.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr std::int32_t kBlock = 256;   // (patch, candidate) pairs per matrix product
constexpr Eigen::Index kChunk = 4096;  // patches whose pairs are sorted and scored together
// Neighbouring patches scored together by the flat-tail kernel: each component's head is loaded once for the tile.
constexpr Eigen::Index kFlatTailTile = 64;

// d of a well-formed flat-tail stage with at least one component; throws mrf3d::Error naming `who` otherwise.
int flat_tail_stage_dim(const EpllFlatTailStage& stage, const char* who) {
  const int k_count = static_cast<int>(stage.head.size());
  const int d = k_count > 0 ? static_cast<int>(stage.head[0].cols()) : 0;
  if (k_count < 1 || stage.log_norm.size() != k_count || stage.tail_weight.size() != k_count ||
      stage.heads_by_dim.size() != static_cast<std::size_t>(k_count) * d * stage.lanes)
    throw Error(std::string(who) + ": the flat-tail stage has no components");
  return d;
}

float squared_norm(const float* c, int d) {
  float cc = 0;
  for (int j = 0; j < d; ++j) cc += c[j] * c[j];
  return cc;
}

// Sizes, candidate ranges (every pair in [−1, K)) and at least one candidate per patch (checked before any work,
// so the error names the first such patch whatever the thread count).
void check_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top, int k_count,
                     int prior_dim) {
  const int d = static_cast<int>(patches.cols());
  const Eigen::Index n = patches.rows();
  if (top < 1) throw Error("EPLL shortlist: top must be >= 1, got " + std::to_string(top));
  if (k_count < 1) throw Error("EPLL shortlist: the stage has no components");
  if (prior_dim != d)
    throw Error("EPLL shortlist: patches have " + std::to_string(d) + " values, the prior " +
                std::to_string(prior_dim));
  const std::size_t pairs = static_cast<std::size_t>(n) * static_cast<std::size_t>(top);
  if (candidates.size() != pairs)
    throw Error("EPLL shortlist: " + std::to_string(candidates.size()) + " candidates for " + std::to_string(n) +
                " patches × " + std::to_string(top));
  const auto m = static_cast<std::size_t>(top);
  for (Eigen::Index i = 0; i < n; ++i) {
    bool any = false;
    for (std::size_t e = static_cast<std::size_t>(i) * m; e < static_cast<std::size_t>(i + 1) * m; ++e) {
      const std::int32_t k = candidates[e];
      if (k < -1 || k >= k_count)
        throw Error("EPLL shortlist: candidate " + std::to_string(k) + " of patch " + std::to_string(i) +
                    " out of range 0-" + std::to_string(k_count - 1));
      any = any || k >= 0;
    }
    if (!any) throw Error("EPLL shortlist: patch " + std::to_string(i) + " has no candidate");
  }
}

// The exact rescoring, component-major: `score(k, block, scores, work)` scores one component for a block of patches.
template <class Score>
void rescore(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top, int k_count,
             int prior_dim, const Score& score_component, std::vector<std::int32_t>& chosen) {
  check_shortlist(patches, candidates, top, k_count, prior_dim);
  const int d = static_cast<int>(patches.cols());
  const Eigen::Index n = patches.rows();
  const std::size_t pairs = static_cast<std::size_t>(n) * static_cast<std::size_t>(top);
  // Chunks of kChunk patches (≈ 1 MB of d = 64 patches, cache-resident while their pairs are gathered), chunks in
  // parallel; inside a chunk the pairs are counting-sorted by component and scored in blocks of kBlock.
  std::vector<float> score(pairs, -std::numeric_limits<float>::infinity());
  const Eigen::Index chunks = (n + kChunk - 1) / kChunk;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, chunks, 1), [&](const tbb::blocked_range<Eigen::Index>& cr) {
    Eigen::MatrixXf in(d, kBlock), work;
    Eigen::RowVectorXf s(kBlock);
    std::vector<std::int32_t> begin(static_cast<std::size_t>(k_count) + 1), fill, order;
    for (Eigen::Index c = cr.begin(); c < cr.end(); ++c) {
      const std::size_t e0 = static_cast<std::size_t>(c * kChunk) * static_cast<std::size_t>(top);
      const std::size_t e1 = static_cast<std::size_t>(std::min(n, (c + 1) * kChunk)) * static_cast<std::size_t>(top);
      group_by_component(candidates, e0, e1, k_count, begin, fill, order);
      for (int k = 0; k < k_count; ++k)
        for (std::int32_t b0 = begin[static_cast<std::size_t>(k)]; b0 < begin[static_cast<std::size_t>(k) + 1];
             b0 += kBlock) {
          const int count = std::min<std::int32_t>(kBlock, begin[static_cast<std::size_t>(k) + 1] - b0);
          const std::int32_t* idx = order.data() + b0;
          for (int j = 0; j < count; ++j)
            std::memcpy(in.col(j).data(), patches.data() + Eigen::Index{idx[j] / top} * d,
                        sizeof(float) * static_cast<std::size_t>(d));
          score_component(k, in.leftCols(count), s.head(count), work);
          for (int j = 0; j < count; ++j) score[static_cast<std::size_t>(idx[j])] = s(j);
        }
    }
  });
  chosen.resize(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::size_t e0 = static_cast<std::size_t>(i) * static_cast<std::size_t>(top);
    std::int32_t best_k = -1;
    float best = -std::numeric_limits<float>::infinity();
    for (int j = 0; j < top; ++j) {
      const std::int32_t k = candidates[e0 + static_cast<std::size_t>(j)];
      if (k < 0) continue;
      const float s = score[e0 + static_cast<std::size_t>(j)];
      if (best_k < 0 || s > best || (s == best && k < best_k)) {
        best = s;
        best_k = k;
      }
    }
    if (best_k < 0) throw Error("EPLL shortlist: patch " + std::to_string(i) + " has no candidate");
    chosen[static_cast<std::size_t>(i)] = best_k;
  }
}

}  // namespace

void rescore_epll_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top,
                            const EpllStage& stage, std::vector<std::int32_t>& chosen) {
  const int k_count = static_cast<int>(stage.whiten.size());
  if (stage.log_norm.size() != k_count) throw Error("EPLL shortlist: the stage has no components");
  rescore(
      patches, candidates, top, k_count, k_count > 0 ? static_cast<int>(stage.whiten[0].cols()) : 0,
      [&](int k, const auto& block, auto scores, Eigen::MatrixXf& work) {
        score_epll_component(stage, k, block, scores, work);
      },
      chosen);
}

void rescore_epll_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top,
                            const EpllFlatTailStage& stage, std::vector<std::int32_t>& chosen, SimdKernel kernel) {
  const int d = flat_tail_stage_dim(stage, "EPLL shortlist");
  const int k_count = static_cast<int>(stage.head.size());
  check_shortlist(patches, candidates, top, k_count, d);
  const Eigen::Index n = patches.rows();
  // Tiles of kTile neighbouring patches: their pairs are grouped by component (neighbours share most candidates)
  // and each component's head (≈ 2 KB at r = 8) is loaded once for all its patches of the tile, which are read in
  // place (no gather). Streaming a head per pair instead was bound by the L2 bandwidth.
  constexpr Eigen::Index kTile = kFlatTailTile;
  chosen.resize(static_cast<std::size_t>(n));
  const Eigen::Index tiles = (n + kTile - 1) / kTile;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, tiles, 4), [&](const tbb::blocked_range<Eigen::Index>& r) {
    const std::size_t m = static_cast<std::size_t>(top), kc = static_cast<std::size_t>(k_count);
    // The tile's pairs by component: patch pointer, ‖c‖², patch within the tile; scores; best so far per patch.
    std::vector<std::int32_t> start(kc + 1), fill(kc), who(static_cast<std::size_t>(kTile) * m), best_k(kTile);
    std::vector<const float*> ptr(static_cast<std::size_t>(kTile) * m);
    std::vector<float> sq(kTile), norm(ptr.size()), out(ptr.size()), best(kTile);
    for (Eigen::Index t = r.begin(); t < r.end(); ++t) {
      const Eigen::Index i0 = t * kTile, i1 = std::min(n, i0 + kTile);
      const int tile = static_cast<int>(i1 - i0);
      std::fill(start.begin(), start.end(), 0);
      for (int il = 0; il < tile; ++il) {
        const float* c = patches.data() + (i0 + il) * d;
        sq[static_cast<std::size_t>(il)] = squared_norm(c, d);
        const std::int32_t* cand = candidates.data() + static_cast<std::size_t>(i0 + il) * m;
        for (std::size_t j = 0; j < m; ++j)
          if (cand[j] >= 0) ++start[static_cast<std::size_t>(cand[j]) + 1];
      }
      for (std::size_t k = 0; k < kc; ++k) start[k + 1] += start[k];
      std::copy(start.begin(), start.end() - 1, fill.begin());
      for (int il = 0; il < tile; ++il) {
        const float* c = patches.data() + (i0 + il) * d;
        const std::int32_t* cand = candidates.data() + static_cast<std::size_t>(i0 + il) * m;
        for (std::size_t j = 0; j < m; ++j) {
          if (cand[j] < 0) continue;
          const auto pos = static_cast<std::size_t>(fill[static_cast<std::size_t>(cand[j])]++);
          ptr[pos] = c;
          norm[pos] = sq[static_cast<std::size_t>(il)];
          who[pos] = il;
        }
      }
      std::fill(best_k.begin(), best_k.end(), -1);
      // Components in increasing order and a strict > : ties keep the lowest component id, as the exact scan.
      for (std::size_t k = 0; k < kc; ++k) {
        const std::size_t b0 = static_cast<std::size_t>(start[k]), b1 = static_cast<std::size_t>(start[k + 1]);
        if (b0 == b1) continue;
        score_epll_component_flat_tail(stage, static_cast<int>(k), ptr.data() + b0, norm.data() + b0,
                                       static_cast<int>(b1 - b0), out.data() + b0, kernel);
        for (std::size_t pos = b0; pos < b1; ++pos) {
          const auto il = static_cast<std::size_t>(who[pos]);
          if (best_k[il] < 0 || out[pos] > best[il]) {
            best[il] = out[pos];
            best_k[il] = static_cast<std::int32_t>(k);
          }
        }
      }
      for (int il = 0; il < tile; ++il)
        chosen[static_cast<std::size_t>(i0 + il)] = best_k[static_cast<std::size_t>(il)];
    }
  });
}

void select_epll_components_flat_tail(const RowMatrixXf& patches, const EpllFlatTailStage& stage,
                                      std::vector<std::int32_t>& chosen, SimdKernel kernel) {
  const int d = flat_tail_stage_dim(stage, "EPLL flat-tail scan");
  const int k_count = static_cast<int>(stage.head.size());
  if (patches.cols() != d)
    throw Error("EPLL flat-tail scan: patches have " + std::to_string(patches.cols()) + " values, the prior " +
                std::to_string(d));
  const Eigen::Index n = patches.rows();
  constexpr Eigen::Index kTile = kFlatTailTile;
  chosen.resize(static_cast<std::size_t>(n));
  const Eigen::Index tiles = (n + kTile - 1) / kTile;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, tiles, 4), [&](const tbb::blocked_range<Eigen::Index>& r) {
    std::vector<const float*> ptr(kTile);
    std::vector<float> sq(kTile), out(kTile), best(kTile);
    for (Eigen::Index t = r.begin(); t < r.end(); ++t) {
      const Eigen::Index i0 = t * kTile, i1 = std::min(n, i0 + kTile);
      const int tile = static_cast<int>(i1 - i0);
      for (int il = 0; il < tile; ++il) {
        const float* c = patches.data() + (i0 + il) * d;
        ptr[static_cast<std::size_t>(il)] = c;
        sq[static_cast<std::size_t>(il)] = squared_norm(c, d);
      }
      std::int32_t* best_k = chosen.data() + i0;
      // Components in increasing order and a strict > : ties keep the lowest component id, as the exact scan.
      for (int k = 0; k < k_count; ++k) {
        score_epll_component_flat_tail(stage, k, ptr.data(), sq.data(), tile, out.data(), kernel);
        for (int il = 0; il < tile; ++il)
          if (k == 0 || out[static_cast<std::size_t>(il)] > best[static_cast<std::size_t>(il)]) {
            best[static_cast<std::size_t>(il)] = out[static_cast<std::size_t>(il)];
            best_k[il] = k;
          }
      }
    }
  });
}

}  // namespace mrf3d

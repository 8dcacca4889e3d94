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

// Sizes and candidate ranges (every pair in [−1, K)).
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
  for (std::size_t e = 0; e < pairs; ++e) {
    const std::int32_t k = candidates[e];
    if (k < -1 || k >= k_count)
      throw Error("EPLL shortlist: candidate " + std::to_string(k) + " of patch " + std::to_string(e / top) +
                  " out of range 0-" + std::to_string(k_count - 1));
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
                            const EpllFlatTailStage& stage, std::vector<std::int32_t>& chosen, FlatTailKernel kernel) {
  const int k_count = static_cast<int>(stage.head.size());
  const int d = k_count > 0 ? static_cast<int>(stage.head[0].cols()) : 0;
  if (stage.log_norm.size() != k_count || stage.tail_weight.size() != k_count ||
      stage.heads_by_dim.size() != static_cast<std::size_t>(k_count) * d * stage.lanes)
    throw Error("EPLL shortlist: the flat-tail stage has no components");
  check_shortlist(patches, candidates, top, k_count, d);
  const Eigen::Index n = patches.rows();
  // Patch-major: a patch (in cache) is scored against its candidates' heads (heads_by_dim, ≈ 2 KB each at r = 8,
  // all K ≈ 400 KB, L2-resident), so no pair is gathered, sorted or scattered.
  chosen.resize(static_cast<std::size_t>(n));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    std::vector<std::int32_t> list(static_cast<std::size_t>(top));
    std::vector<float> scores(static_cast<std::size_t>(top));
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      const std::int32_t* cand = candidates.data() + static_cast<std::size_t>(i) * static_cast<std::size_t>(top);
      int count = 0;
      for (int j = 0; j < top; ++j)
        if (cand[j] >= 0) list[static_cast<std::size_t>(count++)] = cand[j];
      if (count == 0) throw Error("EPLL shortlist: patch " + std::to_string(i) + " has no candidate");
      const float* c = patches.data() + i * d;
      float cc = 0;
      for (int t = 0; t < d; ++t) cc += c[t] * c[t];
      score_epll_candidates_flat_tail(stage, c, cc, list.data(), count, scores.data(), kernel);
      std::int32_t best_k = list[0];
      float best = scores[0];
      for (int j = 1; j < count; ++j) {
        const std::int32_t k = list[static_cast<std::size_t>(j)];
        const float s = scores[static_cast<std::size_t>(j)];
        if (s > best || (s == best && k < best_k)) {
          best = s;
          best_k = k;
        }
      }
      chosen[static_cast<std::size_t>(i)] = best_k;
    }
  });
}

}  // namespace mrf3d

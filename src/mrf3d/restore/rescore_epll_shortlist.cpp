#include "mrf3d/restore/rescore_epll_shortlist.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstring>
#include <limits>
#include <string>

#include "mrf3d/restore/score_epll_component.h"
#include "mrf3d/restore/score_epll_component_flat_tail.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr std::int32_t kBlock = 256;  // (patch, candidate) pairs per matrix product

// The shared body: `score(k, block, squared_norms, scores, work)` scores one component for a block of patches
// (squared_norms: the block's ‖c‖², filled only when need_norms).
template <class Score>
void rescore(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top, int k_count,
             int prior_dim, bool need_norms, const Score& score_component, std::vector<std::int32_t>& chosen) {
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
  // Counting sort of the pairs by component.
  std::vector<std::int32_t> begin(static_cast<std::size_t>(k_count) + 1, 0);
  for (std::size_t e = 0; e < pairs; ++e) {
    const std::int32_t k = candidates[e];
    if (k < -1 || k >= k_count)
      throw Error("EPLL shortlist: candidate " + std::to_string(k) + " of patch " + std::to_string(e / top) +
                  " out of range 0-" + std::to_string(k_count - 1));
    if (k >= 0) ++begin[static_cast<std::size_t>(k) + 1];
  }
  for (int k = 0; k < k_count; ++k) begin[static_cast<std::size_t>(k) + 1] += begin[static_cast<std::size_t>(k)];
  std::vector<std::int32_t> order(static_cast<std::size_t>(begin.back()));
  {
    std::vector<std::int32_t> fill(begin.begin(), begin.end() - 1);
    for (std::size_t e = 0; e < pairs; ++e)
      if (candidates[e] >= 0)
        order[static_cast<std::size_t>(fill[static_cast<std::size_t>(candidates[e])]++)] = static_cast<std::int32_t>(e);
  }
  struct Block {
    std::int32_t k, start, count;  // component, first entry of `order`, entries
  };
  std::vector<Block> blocks;
  for (int k = 0; k < k_count; ++k)
    for (std::int32_t s = begin[static_cast<std::size_t>(k)]; s < begin[static_cast<std::size_t>(k) + 1]; s += kBlock)
      blocks.push_back({k, s, std::min<std::int32_t>(kBlock, begin[static_cast<std::size_t>(k) + 1] - s)});
  // Score of every pair (pair-major like candidates).
  std::vector<float> score(pairs, -std::numeric_limits<float>::infinity());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 4),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      Eigen::MatrixXf in(d, kBlock), work;
                      Eigen::RowVectorXf s(kBlock), sq(kBlock);
                      for (std::size_t bi = r.begin(); bi < r.end(); ++bi) {
                        const Block& blk = blocks[bi];
                        const std::int32_t* idx = order.data() + blk.start;
                        for (int j = 0; j < blk.count; ++j)
                          std::memcpy(in.col(j).data(), patches.data() + Eigen::Index{idx[j] / top} * d,
                                      sizeof(float) * static_cast<std::size_t>(d));
                        if (need_norms) sq.head(blk.count) = in.leftCols(blk.count).colwise().squaredNorm();
                        score_component(blk.k, in.leftCols(blk.count), sq.head(blk.count), s.head(blk.count), work);
                        for (int j = 0; j < blk.count; ++j) score[static_cast<std::size_t>(idx[j])] = s(j);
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
      patches, candidates, top, k_count, k_count > 0 ? static_cast<int>(stage.whiten[0].cols()) : 0, false,
      [&](int k, const auto& block, const auto&, auto scores, Eigen::MatrixXf& work) {
        score_epll_component(stage, k, block, scores, work);
      },
      chosen);
}

void rescore_epll_shortlist(const RowMatrixXf& patches, const std::vector<std::int32_t>& candidates, int top,
                            const EpllFlatTailStage& stage, std::vector<std::int32_t>& chosen) {
  const int k_count = static_cast<int>(stage.head.size());
  if (stage.log_norm.size() != k_count || stage.tail_weight.size() != k_count)
    throw Error("EPLL shortlist: the flat-tail stage has no components");
  rescore(
      patches, candidates, top, k_count, k_count > 0 ? static_cast<int>(stage.head[0].cols()) : 0, true,
      [&](int k, const auto& block, const auto& sq, auto scores, Eigen::MatrixXf& work) {
        score_epll_component_flat_tail(stage, k, block, sq, scores, work);
      },
      chosen);
}

}  // namespace mrf3d

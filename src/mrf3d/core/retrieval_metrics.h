#pragma once
// Retrieval metrics for ranked lists with category relevance (seed §2.6): precision–recall curves, average
// precision (MeanAP is its mean over queries, [Yilmaz and Aslam, 2006]) and NDCG.
//
// A ranking is given as its relevance pattern: relevant[r] != 0 when the item at rank r (0-based) is relevant to
// the query (same category). num_relevant is the number of relevant items in the whole database (R >= 1), so a
// truncated ranking that misses some relevant items is penalised.
#include <cstdint>
#include <span>
#include <vector>

namespace mrf3d {

// One point of a precision–recall curve.
struct PrecisionRecallPoint {
  double recall = 0;     // relevant items found so far / R
  double precision = 0;  // relevant items found so far / items returned so far
};

// Precision and recall after each rank: out[r] is the point after the first r + 1 items.
// Inputs: relevant (the ranking's relevance pattern), num_relevant (R >= 1, at least the ones in `relevant`).
// Throws mrf3d::Error on R < 1 or R smaller than the relevant items in the list.
std::vector<PrecisionRecallPoint> compute_precision_recall(std::span<const std::uint8_t> relevant, int num_relevant);

// Interpolated precision at the given recall levels: P(r) = max{precision of points with recall >= r} (0 where no
// point reaches r), the usual form for averaging curves over queries (SHREC).
std::vector<double> interpolate_precision(std::span<const PrecisionRecallPoint> curve,
                                          std::span<const double> recall_levels);

// Non-interpolated average precision: AP = (1/R) Σ_{r : relevant[r]} P@(r+1), P@k = relevant in the top k / k.
// Relevant items missing from the list contribute 0. Same preconditions as compute_precision_recall.
double compute_average_precision(std::span<const std::uint8_t> relevant, int num_relevant);

// NDCG as in seed §2.6:  NDCG = Σ_{n=1}^{N} Relevant_n / log2(n + 1)  /  Σ_{n=1}^{R} 1 / log2(n + 1).
// The seed writes the normaliser's sum up to N as well; read literally (over the whole list) NDCG could not
// exceed about R/N·(log factor) — below 0.1 on SHREC'09 (R = 18, N = 720) — and the seed's Table 2.1 reports
// 0.5–0.6, so its normaliser is the ideal ranking's DCG (all R relevant items first), the standard definition;
// the two coincide when every item is relevant. Result in [0, 1], 1 iff the R relevant items come first.
double compute_ndcg(std::span<const std::uint8_t> relevant, int num_relevant);

}  // namespace mrf3d

#pragma once
// Diagnosis of the RTF pairwise term (issue 4): does any matcher give neighbouring query patches matched points
// that are more consistent in relevant (same-category) database models than in irrelevant ones?
// For the top-M unary candidates of every query it compares, relevant vs irrelevant:
//   voxel    the index's voxel-forest matches (the seed's matcher; what rtf uses),
//   exact    each query feature's nearest database feature of that model by descriptor distance, among all of
//            them, its mesh's (keypoints and dense) or its training scans' keypoints (--train-scans), all recomputed
//            with the index's SISI settings (or another support radius) and the build's seed streams,
// with the measures over the query graph's edges (i, j), all in units of the model's bounding-box diagonal:
//   spread      ‖v_i − v_j‖,
//   geometric   |‖v_i − v_j‖ − s‖p_i − p_j‖| with the scale s from the bounding boxes or the SISI scales,
//   consistent  the fraction of edges with |‖v_i − v_j‖ − s‖p_i − p_j‖| < 0.5·s‖p_i − p_j‖ (higher = more),
//   agreement   over all pairs of query patches (not the edges), the Pearson correlation of the query's and the
//               matched points' pair distances, the statistic of the default pairwise term (higher = more),
// and, without matched points, the support coherence of model n's pooled unary scores u over the edges,
//   jaccard     Σ min(u_i, u_j) / Σ max(u_i, u_j),   cosine   Σ u_i u_j / Σ (u_i² + u_j²)/2,
// reported as relevant / irrelevant means, the per-query AUC (probability that a relevant candidate beats an
// irrelevant one), and the MeanAP of re-ranking the candidates by unary·exp(−α·measure).
#include <cstdint>
#include <string>
#include <vector>

namespace mrf3d::bench {

struct RtfPairwiseBenchOptions {
  std::string index;             // RTF index
  std::string db;                // the database folder it was built from (one sub-folder per category)
  std::string queries;           // query folder
  std::string cache;             // database features cache file (written when missing; "" = none)
  int top = 20;                  // unary candidates per query
  int dense_points = 1000;       // the build's --dense-points
  int dense_scales = 2;          // the build's --dense-scales
  std::uint64_t build_seed = 1;  // the build's --seed (the models' feature streams)
  int train_scans = 0;           // also match against the keypoints of this many training scans per model
                                 // (as the build's --train-scans, views 2–4)
  std::uint64_t seed = 0;        // eval retrieval's --seed (the queries' streams)
  double support_radius = 0;     // the exact matchers' spin-image support in units of the keypoint scale, database
                                 // and query alike (0 = the index's); the keypoints stay the same
  int threads = 0;
};

int run_rtf_pairwise_bench(const RtfPairwiseBenchOptions& options);

}  // namespace mrf3d::bench

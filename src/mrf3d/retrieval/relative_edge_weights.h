#pragma once
// The pairwise term's edge weights against the query's own chance level (PairwiseChance::query in rtf_index.h):
// for one database model n, wⁿ_ij = ‖vᵢⁿ − vⱼⁿ‖ / cⁿ · ρ, where cⁿ is the mean distance of two of the query's
// matched points in n (over all pairs). The weights then say how much closer neighbouring query patches land in n than
// two patches taken at random — whatever n's size or unit, and whether its matches spread over the whole model or
// crowd into a few voxels (with a fixed per-model scale, a model whose matches all fall in one voxel has only
// zero-length edges and looks perfectly consistent; here it gets the chance weight ρ on every edge).
#include <span>
#include <vector>

#include "mrf3d/core/solve_quadratic_mrf.h"
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

// Mean ‖v_i − v_j‖ over all ordered pairs i ≠ j of the matched points (0 for fewer than two). Equal points are
// grouped first, so matches to a few voxel centres (d³ = 64 at most) cost O(n log n + distinct²), not O(n²).
double mean_pair_distance(const Points3f& matched);

// ‖vᵢ − vⱼ‖ · scale per edge (the index's per-model scale, PairwiseChance::model). Inputs: matched (n × 3),
// edges (ids in [0, n)).
std::vector<float> scaled_edge_lengths(const Points3f& matched, std::span<const GraphEdge> edges, float scale);

// Inputs: matched (n × 3, one model's matched points), edges (the query graph), chance (cⁿ, from
//   mean_pair_distance), rho (the scale ρ > 0).
// Output: one weight per edge, ‖vᵢ − vⱼ‖ / chance · ρ; ρ on every edge when chance is 0 (all matches in one place).
std::vector<float> relative_edge_weights(const Points3f& matched, std::span<const GraphEdge> edges, double chance,
                                         double rho);

}  // namespace mrf3d

#pragma once
// Distances between two surfaces, each given as dense point samples (see sample_surface):
//  chamfer   = mean_{a∈A} d(a,B) / 2 + mean_{b∈B} d(b,A) / 2   (symmetric, in input units)
//  hausdorff = max(max_a d(a,B), max_b d(b,A))
//  coverage  = fraction of A's samples within `tolerance` of B (how much of A the other surface covers).
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

struct SurfaceComparison {
  double chamfer = 0;      // symmetric mean distance
  double hausdorff = 0;    // symmetric max distance
  double mean_a_to_b = 0;  // mean over A of distance to B
  double mean_b_to_a = 0;  // mean over B of distance to A
  double coverage = 0;     // fraction of A within tolerance of B, in [0,1]
  double tolerance = 0;    // the tolerance used
};

// Inputs:
//   a, b       non-empty point samples of the two surfaces (finite coordinates)
//   tolerance  coverage distance, ≥ 0 (a sample of A counts as covered if d(a,B) ≤ tolerance)
// Output: the figures above. Distances are point-to-nearest-sample, so they overestimate point-to-surface
// distances by about the sample spacing: sample densely. Throws mrf3d::Error if a or b is empty, holds a non-finite
// coordinate, or tolerance is negative or not finite. Runs in parallel; deterministic.
SurfaceComparison compare_surfaces(const Points3f& a, const Points3f& b, double tolerance);

}  // namespace mrf3d

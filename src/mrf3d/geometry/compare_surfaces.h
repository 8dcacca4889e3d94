#pragma once
// Distances between two surfaces, each given as dense point samples (see sample_surface):
//  chamfer   = mean_{a∈A} d(a,B) / 2 + mean_{b∈B} d(b,A) / 2   (symmetric, in input units)
//  hausdorff = max(max_a d(a,B), max_b d(b,A))
//  coverage  = fraction of A's samples within `tolerance` of B (how much of A the other surface covers).
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

struct SurfaceComparison {
  double chamfer = 0;       // symmetric mean distance
  double hausdorff = 0;     // symmetric max distance
  double mean_a_to_b = 0;   // mean over A of distance to B
  double mean_b_to_a = 0;   // mean over B of distance to A
  double coverage = 0;      // fraction of A within tolerance of B, in [0,1]
  double tolerance = 0;     // the tolerance used
};

SurfaceComparison compare_surfaces(const Points3f& a, const Points3f& b, double tolerance);

}  // namespace mrf3d

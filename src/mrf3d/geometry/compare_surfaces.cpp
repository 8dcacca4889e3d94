#include "mrf3d/geometry/compare_surfaces.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/geometry/validate.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

struct Directed {
  double mean = 0;          // mean distance from the queries to the tree's points
  double max = 0;           // largest such distance
  Eigen::Index within = 0;  // queries within tolerance
};

// Distances from every row of `from` to its nearest point of `tree`, summed in a fixed order (deterministic).
Directed directed(const Points3f& from, const KdTree3f& tree, double tolerance) {
  const Eigen::Index n = from.rows();
  std::vector<float> d2(static_cast<std::size_t>(n));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 1024), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i)
      d2[static_cast<std::size_t>(i)] = tree.nearest(from.row(i).transpose()).second;
  });
  Directed out;
  double sum = 0;
  const double tol2 = tolerance * tolerance;
  for (const float s : d2) {
    const double d = std::sqrt(static_cast<double>(s));
    sum += d;
    out.max = std::max(out.max, d);
    out.within += static_cast<double>(s) <= tol2 ? 1 : 0;
  }
  out.mean = sum / static_cast<double>(n);
  return out;
}

}  // namespace

SurfaceComparison compare_surfaces(const Points3f& a, const Points3f& b, double tolerance) {
  if (a.rows() == 0) throw Error("compare_surfaces: surface A has no samples");
  if (b.rows() == 0) throw Error("compare_surfaces: surface B has no samples");
  if (!std::isfinite(tolerance) || tolerance < 0)
    throw Error("compare_surfaces: tolerance " + std::to_string(tolerance) + " is not a finite value >= 0");
  require_finite(a, "compare_surfaces: surface A sample");
  require_finite(b, "compare_surfaces: surface B sample");
  const KdTree3f tree_a(a);
  const KdTree3f tree_b(b);
  const Directed ab = directed(a, tree_b, tolerance);
  const Directed ba = directed(b, tree_a, tolerance);
  SurfaceComparison c;
  c.mean_a_to_b = ab.mean;
  c.mean_b_to_a = ba.mean;
  c.chamfer = 0.5 * (ab.mean + ba.mean);
  c.hausdorff = std::max(ab.max, ba.max);
  c.coverage = static_cast<double>(ab.within) / static_cast<double>(a.rows());
  c.tolerance = tolerance;
  return c;
}

}  // namespace mrf3d

#include "mrf3d/geometry/sample_surface.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr Eigen::Index kBlock = 4096;  // samples per derived generator
}  // namespace

Points3f sample_surface(const TriangleMesh& mesh, int count, Rng& rng) {
  if (count < 0) throw Error("sample_surface: sample count " + std::to_string(count) + " is negative");
  const Eigen::Index m = mesh.num_triangles();
  if (m == 0) throw Error("sample_surface: the mesh has no triangles");
  const Points3f& v = mesh.vertices();
  const Triangles3i& f = mesh.triangles();

  // Cumulative areas (times 2) in double, so that tiny triangles of a big mesh keep their share.
  std::vector<double> cumulative(static_cast<std::size_t>(m));
  double total = 0;
  for (Eigen::Index t = 0; t < m; ++t) {
    const Eigen::Vector3d a = v.row(f(t, 0)).cast<double>();
    const Eigen::Vector3d b = v.row(f(t, 1)).cast<double>();
    const Eigen::Vector3d c = v.row(f(t, 2)).cast<double>();
    total += (b - a).cross(c - a).norm();
    cumulative[static_cast<std::size_t>(t)] = total;
  }
  if (!(total > 0) || !std::isfinite(total))
    throw Error("sample_surface: the mesh has zero total area (" + std::to_string(m) + " triangles, all degenerate)");

  const std::uint64_t seed = rng();
  Points3f out(count, 3);
  const Eigen::Index blocks = (count + kBlock - 1) / kBlock;
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, blocks, 1), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index blk = r.begin(); blk != r.end(); ++blk) {
      Rng local = derive_rng(seed, static_cast<std::uint64_t>(blk));
      std::uniform_real_distribution<double> pick(0.0, total);
      std::uniform_real_distribution<float> unit(0.0f, 1.0f);
      const Eigen::Index end = std::min<Eigen::Index>(count, (blk + 1) * kBlock);
      for (Eigen::Index i = blk * kBlock; i < end; ++i) {
        // First triangle whose cumulative area exceeds the draw: never a zero-area one.
        const double x = pick(local);
        auto it = std::upper_bound(cumulative.begin(), cumulative.end(), x);
        if (it == cumulative.end()) it = std::lower_bound(cumulative.begin(), cumulative.end(), total);  // rounding
        const auto t = static_cast<Eigen::Index>(it - cumulative.begin());
        const float s = std::sqrt(unit(local));
        const float r2 = unit(local);
        const Eigen::RowVector3f a = v.row(f(t, 0)), b = v.row(f(t, 1)), c = v.row(f(t, 2));
        out.row(i) = (1.0f - s) * a + (s * (1.0f - r2)) * b + (s * r2) * c;
      }
    }
  });
  return out;
}

}  // namespace mrf3d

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

// Lower end of guide bucket b of `buckets` over [0, total) (the last bucket's upper end is total).
double bucket_start(std::size_t b, std::size_t buckets, double total) {
  return b >= buckets ? total : total * (static_cast<double>(b) / static_cast<double>(buckets));
}
}  // namespace

SurfaceAreaTable surface_area_table(const TriangleMesh& mesh) {
  const Eigen::Index m = mesh.num_triangles();
  const Points3f& v = mesh.vertices();
  const Triangles3i& f = mesh.triangles();
  SurfaceAreaTable table;
  // Cumulative areas (times 2) in double, so that tiny triangles of a big mesh keep their share.
  // The areas in parallel, then summed in triangle order.
  table.cumulative.resize(static_cast<std::size_t>(m));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, m, 4096), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index t = r.begin(); t != r.end(); ++t) {
      const Eigen::Vector3d a = v.row(f(t, 0)).cast<double>();
      const Eigen::Vector3d b = v.row(f(t, 1)).cast<double>();
      const Eigen::Vector3d c = v.row(f(t, 2)).cast<double>();
      table.cumulative[static_cast<std::size_t>(t)] = (b - a).cross(c - a).norm();
    }
  });
  double total = 0;
  for (double& c : table.cumulative) c = total += c;
  table.total = total;
  if (!(total > 0) || !std::isfinite(total)) return table;
  // Guide buckets over [0, total): the answer to a draw in bucket b lies in [guide[b], guide[b + 1]], so the
  // binary search runs over a few triangles instead of all (the same answer: upper_bound over the whole table).
  const auto buckets = static_cast<std::size_t>(m);
  table.guide.resize(buckets + 1);
  std::size_t t = 0;  // one sweep: guide[b] = upper_bound(cumulative, bucket_start(b)), cumulative non-decreasing
  for (std::size_t b = 0; b <= buckets; ++b) {
    const double start = bucket_start(b, buckets, total);
    while (t < table.cumulative.size() && table.cumulative[t] <= start) ++t;
    table.guide[b] = static_cast<int>(t);
  }
  return table;
}

Points3f sample_surface(const TriangleMesh& mesh, int count, Rng& rng) {
  return sample_surface(mesh, surface_area_table(mesh), count, rng);
}

Points3f sample_surface(const TriangleMesh& mesh, const SurfaceAreaTable& table, int count, Rng& rng) {
  if (count < 0) throw Error("sample_surface: sample count " + std::to_string(count) + " is negative");
  const Eigen::Index m = mesh.num_triangles();
  if (m == 0) throw Error("sample_surface: the mesh has no triangles");
  if (static_cast<Eigen::Index>(table.cumulative.size()) != m)
    throw Error("sample_surface: the area table has " + std::to_string(table.cumulative.size()) +
                " triangles, the mesh " + std::to_string(m));
  const Points3f& v = mesh.vertices();
  const Triangles3i& f = mesh.triangles();
  const std::vector<double>& cumulative = table.cumulative;
  const double total = table.total;
  if (!(total > 0) || !std::isfinite(total))
    throw Error("sample_surface: the mesh has zero total area (" + std::to_string(m) + " triangles, all degenerate)");
  const auto buckets = table.guide.size() - 1;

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
        // The draw's bucket, corrected for rounding so that bucket_start(bk) <= x < bucket_start(bk + 1).
        auto bk = static_cast<std::size_t>(
            std::clamp(x / total * static_cast<double>(buckets), 0.0, static_cast<double>(buckets - 1)));
        while (bk > 0 && x < bucket_start(bk, buckets, total)) --bk;
        while (bk + 1 < buckets && x >= bucket_start(bk + 1, buckets, total)) ++bk;
        auto it =
            x < bucket_start(bk, buckets, total) || x >= bucket_start(bk + 1, buckets, total)
                ? std::upper_bound(cumulative.begin(), cumulative.end(), x)  // outside [0, total): all
                : std::upper_bound(cumulative.begin() + table.guide[bk], cumulative.begin() + table.guide[bk + 1], x);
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

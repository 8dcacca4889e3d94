#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

TriangleMesh unit_square() {
  Points3f v(4, 3);
  v << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  Triangles3i f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  return TriangleMesh(v, f);
}

}  // namespace

TEST(SampleSurface, UnitSquareIsUniform) {
  Rng rng(42);
  const int count = 40000;
  const Points3f s = sample_surface(unit_square(), count, rng);
  ASSERT_EQ(s.rows(), count);
  int quadrant[4] = {0, 0, 0, 0};
  int upper_triangle = 0;  // y > x: the second triangle
  for (int i = 0; i < count; ++i) {
    ASSERT_GE(s(i, 0), 0.0f);
    ASSERT_LE(s(i, 0), 1.0f);
    ASSERT_GE(s(i, 1), 0.0f);
    ASSERT_LE(s(i, 1), 1.0f);
    ASSERT_EQ(s(i, 2), 0.0f);
    quadrant[(s(i, 0) > 0.5f) + 2 * (s(i, 1) > 0.5f)]++;
    upper_triangle += s(i, 1) > s(i, 0);
  }
  const Eigen::RowVector3d mean = s.cast<double>().colwise().mean();
  EXPECT_NEAR(mean.x(), 0.5, 0.005);
  EXPECT_NEAR(mean.y(), 0.5, 0.005);
  // Each quadrant holds a quarter (binomial σ ≈ 87 samples), each triangle a half.
  for (const int q : quadrant) EXPECT_NEAR(q, count / 4, 450);
  EXPECT_NEAR(upper_triangle, count / 2, 500);
  // Uniform within a triangle too: the centroid of the lower triangle's samples is its centroid (2/3, 1/3).
  Eigen::Vector2d lower = Eigen::Vector2d::Zero();
  for (int i = 0; i < count; ++i)
    if (s(i, 1) <= s(i, 0)) lower += Eigen::Vector2d(s(i, 0), s(i, 1));
  lower /= count - upper_triangle;
  EXPECT_NEAR(lower.x(), 2.0 / 3.0, 0.005);
  EXPECT_NEAR(lower.y(), 1.0 / 3.0, 0.005);
}

TEST(SampleSurface, AreaWeightedAndDeterministic) {
  // A 1×1 triangle and a 3×3 triangle far apart: 9× more samples on the big one; a degenerate one gets none.
  Points3f v(9, 3);
  v << 0, 0, 0, 1, 0, 0, 0, 1, 0,    //
      10, 0, 0, 13, 0, 0, 10, 3, 0,  //
      -5, -5, -5, -5, -5, -5, -4, -4, -4;
  Triangles3i f(3, 3);
  f << 0, 1, 2, 3, 4, 5, 6, 7, 8;
  const TriangleMesh mesh(v, f);
  Rng rng(1);
  const Points3f s = sample_surface(mesh, 20000, rng);
  int big = 0;
  for (int i = 0; i < s.rows(); ++i) {
    ASSERT_GE(s(i, 0), 0.0f) << "sample on the degenerate triangle";
    big += s(i, 0) >= 10.0f;
  }
  EXPECT_NEAR(big / 20000.0, 0.9, 0.01);

  Rng a(99), b(99), c(100);
  const Points3f sa = sample_surface(mesh, 10000, a);
  EXPECT_EQ(sa, sample_surface(mesh, 10000, b));
  EXPECT_NE(sa, sample_surface(mesh, 10000, c));
  EXPECT_EQ(sample_surface(mesh, 0, a).rows(), 0);
}

TEST(SampleSurface, RejectsZeroAreaAndNegativeCount) {
  Rng rng(0);
  Points3f v(3, 3);
  v << 0, 0, 0, 1, 1, 1, 2, 2, 2;  // collinear
  Triangles3i f(1, 3);
  f << 0, 1, 2;
  EXPECT_THROW(sample_surface(TriangleMesh(v, f), 10, rng), Error);
  EXPECT_THROW(sample_surface(TriangleMesh(), 10, rng), Error);
  EXPECT_THROW(sample_surface(unit_square(), -1, rng), Error);
}

// The guide buckets only narrow the triangle search: the samples are those of a search over the whole area table
// (the code before the table, restated here), bit for bit, on triangles of very different sizes and zero-area ones.
TEST(SampleSurface, GuideBucketsPickTheFullSearchTriangle) {
  Rng mesh_rng(12);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int m = 3000;
  Points3f v(3 * m, 3);
  Triangles3i f(m, 3);
  for (int t = 0; t < m; ++t) {
    const float size = t % 97 == 0 ? 0.0f : std::pow(10.0f, -3.0f * u(mesh_rng));  // 1 … 1e-3, some degenerate
    const Eigen::RowVector3f o(u(mesh_rng), u(mesh_rng), u(mesh_rng));
    v.row(3 * t) = o;
    v.row(3 * t + 1) = o + size * Eigen::RowVector3f(u(mesh_rng), u(mesh_rng), 0);
    v.row(3 * t + 2) = o + size * Eigen::RowVector3f(0, u(mesh_rng), u(mesh_rng));
    f.row(t) << 3 * t, 3 * t + 1, 3 * t + 2;
  }
  const TriangleMesh mesh(v, f);
  const SurfaceAreaTable table = surface_area_table(mesh);
  ASSERT_EQ(table.cumulative.size(), static_cast<std::size_t>(m));
  double area = 0;  // the area as SISI summed it before the table
  for (int t = 0; t < m; ++t) {
    const Eigen::Vector3d a = v.row(f(t, 0)).transpose().cast<double>();
    const Eigen::Vector3d b = v.row(f(t, 1)).transpose().cast<double>();
    const Eigen::Vector3d c = v.row(f(t, 2)).transpose().cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  EXPECT_EQ(0.5 * table.total, area);

  const int count = 3 * 4096 + 17;  // several generator blocks
  Rng r1(5), r2(5);
  const Points3f got = sample_surface(mesh, table, count, r1);
  const std::uint64_t seed = r2();
  for (int blk = 0; blk * 4096 < count; ++blk) {  // the reference: one generator per block of 4096 samples
    Rng local = derive_rng(seed, static_cast<std::uint64_t>(blk));
    std::uniform_real_distribution<double> pick(0.0, table.total);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    for (int i = blk * 4096; i < std::min(count, (blk + 1) * 4096); ++i) {
      const double x = pick(local);
      auto it = std::upper_bound(table.cumulative.begin(), table.cumulative.end(), x);
      if (it == table.cumulative.end())
        it = std::lower_bound(table.cumulative.begin(), table.cumulative.end(), table.total);
      const auto t = static_cast<Eigen::Index>(it - table.cumulative.begin());
      const float s = std::sqrt(unit(local));
      const float r = unit(local);
      const Eigen::RowVector3f a = v.row(f(t, 0)), b = v.row(f(t, 1)), c = v.row(f(t, 2));
      const Eigen::RowVector3f expected = (1.0f - s) * a + (s * (1.0f - r)) * b + (s * r) * c;
      ASSERT_EQ(got.row(i), expected) << "sample " << i;
    }
  }
  TriangleMesh other(v.topRows(3), f.topRows(1));
  Rng r3(1);
  EXPECT_THROW(sample_surface(other, table, 10, r3), Error);  // not this mesh's table
}

#include <gtest/gtest.h>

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

#include <gtest/gtest.h>

#include "mrf3d/geometry/compare_surfaces.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

// Grid samples of the square [0, x_max] × [0, 1] at height z, spacing 1/(n−1).
Points3f grid(int n, float z, float x_max = 1.0f) {
  const float h = 1.0f / static_cast<float>(n - 1);
  const int nx = static_cast<int>(x_max / h + 0.5f) + 1;
  Points3f p(static_cast<Eigen::Index>(nx) * n, 3);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < n; ++j) p.row(static_cast<Eigen::Index>(i) * n + j) << i * h, j * h, z;
  return p;
}

TriangleMesh square(float z) {
  Points3f v(4, 3);
  v << 0, 0, z, 1, 0, z, 1, 1, z, 0, 1, z;
  Triangles3i f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  return TriangleMesh(v, f);
}

}  // namespace

TEST(CompareSurfaces, ParallelPlanesOneCentimetreApart) {
  const Points3f a = grid(101, 0.0f), b = grid(101, 0.01f);
  const SurfaceComparison c = compare_surfaces(a, b, 0.02);
  EXPECT_NEAR(c.chamfer, 0.01, 1e-6);
  EXPECT_NEAR(c.hausdorff, 0.01, 1e-6);
  EXPECT_NEAR(c.mean_a_to_b, 0.01, 1e-6);
  EXPECT_NEAR(c.mean_b_to_a, 0.01, 1e-6);
  EXPECT_DOUBLE_EQ(c.coverage, 1.0);
  EXPECT_DOUBLE_EQ(c.tolerance, 0.02);
  EXPECT_DOUBLE_EQ(compare_surfaces(a, b, 0.005).coverage, 0.0);

  // Independent random samples: nearest-sample distances slightly exceed the true 1 cm.
  Rng ra(1), rb(2);
  const int n = 40000;
  const SurfaceComparison r =
      compare_surfaces(sample_surface(square(0), n, ra), sample_surface(square(0.01f), n, rb), 0.02);
  EXPECT_GT(r.chamfer, 0.0099);
  EXPECT_LT(r.chamfer, 0.0115);
  EXPECT_GT(r.hausdorff, 0.01);
  EXPECT_LT(r.hausdorff, 0.025);
  EXPECT_GT(r.coverage, 0.99);
}

TEST(CompareSurfaces, HalfPlaneAgainstFullPlane) {
  const Points3f half = grid(201, 0.0f, 0.5f), full = grid(201, 0.0f);
  const SurfaceComparison h = compare_surfaces(half, full, 0.001);
  EXPECT_DOUBLE_EQ(h.coverage, 1.0);  // all of the half plane lies on the full one
  EXPECT_NEAR(h.mean_a_to_b, 0.0, 1e-7);
  const SurfaceComparison f = compare_surfaces(full, half, 0.001);
  EXPECT_NEAR(f.coverage, 0.5, 0.01);        // only half of the full plane is covered
  EXPECT_NEAR(f.hausdorff, 0.5, 1e-6);       // the far edge x = 1 is 0.5 from the half plane
  EXPECT_NEAR(f.mean_a_to_b, 0.125, 0.005);  // mean over x ∈ [0,1] of max(0, x − 0.5)
  EXPECT_DOUBLE_EQ(f.chamfer, h.chamfer);    // symmetric
  EXPECT_DOUBLE_EQ(f.hausdorff, h.hausdorff);
}

TEST(CompareSurfaces, RejectsEmptyInputsAndBadTolerance) {
  const Points3f a = grid(5, 0.0f), empty(0, 3);
  EXPECT_THROW(compare_surfaces(a, empty, 0.01), Error);
  EXPECT_THROW(compare_surfaces(empty, a, 0.01), Error);
  EXPECT_THROW(compare_surfaces(a, a, -1.0), Error);
  Points3f bad = a;
  bad(3, 0) = std::numeric_limits<float>::infinity();
  try {
    compare_surfaces(a, bad, 0.01);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("surface B sample 3"), std::string::npos) << e.what();
  }
}

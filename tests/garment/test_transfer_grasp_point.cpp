#include <gtest/gtest.h>

#include "garment_shapes.h"
#include "mrf3d/garment/transfer_grasp_point.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

// An n × n grid of size.x × size.y in a z = const plane (x across, y up), moved by offset.
TriangleMesh grid(int n, const Eigen::Vector3f& size, const Eigen::Vector3f& offset) {
  return test::grid_sheet(n, n, offset, {size.x(), 0, 0}, {0, size.y(), 0});
}

TEST(GraspPointTransfer, MapsEveryVertexOfAStretchedCopyToItself) {
  // The same grid stretched per axis and moved: every vertex lands on its copy (the centroid of a symmetric grid is
  // its centre under any per-axis stretch).
  const TriangleMesh a = grid(11, {0.4f, 0.6f, 0}, {0, 0, 0});
  const TriangleMesh b = grid(11, {1.0f, 0.3f, 0}, {2.0f, -1.0f, 0.5f});
  const GraspPointTransfer transfer(a, b);
  for (Eigen::Index i = 0; i < a.vertices().rows(); ++i) {
    const Eigen::Vector3f p = a.vertices().row(i).transpose();
    EXPECT_EQ(transfer.to_vertex(p), i);
    EXPECT_NEAR((transfer.map(p) - b.vertices().row(i).transpose()).norm(), 0.0f, 1e-5f) << i;
  }
}

TEST(GraspPointTransfer, ScalesEachSideOfTheMirrorPlanesByItsOwnExtent) {
  // a: a unit square plus a thin strip to its right ([1, 3] × [0, 0.1]): area 1.2, centroid x = (0.5 + 0.2·2) / 1.2
  // = 0.75, so the low side extends 0.75 and the high side 2.25. b: a symmetric 2 × 1 grid, centroid x = 1.
  const TriangleMesh square = grid(11, {1.0f, 1.0f, 0}, {0, 0, 0});
  const TriangleMesh strip = grid(11, {2.0f, 0.1f, 0}, {1.0f, 0, 0});
  Points3f v(square.vertices().rows() + strip.vertices().rows(), 3);
  v << square.vertices(), strip.vertices();
  Triangles3i t(square.triangles().rows() + strip.triangles().rows(), 3);
  t << square.triangles(), strip.triangles().array() + static_cast<int>(square.vertices().rows());
  const TriangleMesh a(std::move(v), std::move(t));
  const Eigen::Vector3f ca = surface_area_centroid(a);
  EXPECT_NEAR(ca.x(), 0.75f, 1e-5f);
  const TriangleMesh b = grid(21, {2.0f, 1.0f, 0}, {0, 0, 0});
  const GraspPointTransfer transfer(a, b);
  const float high = 0.75f + 0.5f * 2.25f, low = 0.75f - 0.5f * 0.75f;  // halfway to each edge
  EXPECT_NEAR(transfer.map({high, ca.y(), 0}).x(), 1.5f, 1e-5f);
  EXPECT_NEAR(transfer.map({low, ca.y(), 0}).x(), 0.5f, 1e-5f);
  EXPECT_NEAR(transfer.map(ca).x(), 1.0f, 1e-5f);       // centroid to centroid
  EXPECT_GT(transfer.map({0.76f, 0.5f, 0}).x(), 1.0f);  // the side of the plane is kept
  EXPECT_LT(transfer.map({0.74f, 0.5f, 0}).x(), 1.0f);
}

TEST(GraspPointTransfer, RefusesAMeshWithoutArea) {
  const TriangleMesh a = grid(5, {1.0f, 1.0f, 0}, {0, 0, 0});
  const TriangleMesh flat = grid(5, {1.0f, 0.0f, 0}, {0, 0, 0});  // every triangle degenerate
  EXPECT_THROW(GraspPointTransfer(a, flat), Error);
  EXPECT_THROW(surface_area_centroid(flat), Error);
}

}  // namespace
}  // namespace mrf3d

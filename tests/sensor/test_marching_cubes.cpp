#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "mrf3d/sensor/marching_cubes.h"
#include "mrf3d/sensor/marching_cubes_tables.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

// Every undirected edge is used by exactly two triangles, once in each direction (closed, consistently oriented).
void expect_watertight(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (Eigen::Index t = 0; t < mesh.num_triangles(); ++t)
    for (int e = 0; e < 3; ++e) ++directed[{mesh.triangles()(t, e), mesh.triangles()(t, (e + 1) % 3)}];
  int bad = 0;
  for (const auto& [edge, count] : directed) {
    const auto it = directed.find({edge.second, edge.first});
    if (count != 1 || it == directed.end() || it->second != 1) ++bad;
  }
  EXPECT_EQ(bad, 0) << "of " << directed.size() << " directed edges";
}

struct SphereGrid {
  Eigen::Vector3i dims{40, 36, 38};
  Eigen::Vector3f centre{19.3f, 17.6f, 18.45f};
  float radius = 12.3f;
  std::vector<float> values;
  SphereGrid() {
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) values.push_back((Eigen::Vector3f(i, j, k) - centre).norm() - radius);
  }
  SdfGridView view() const {
    SdfGridView g;
    g.dims = dims;
    g.values_f32 = values.data();
    return g;
  }
};

TEST(MarchingCubes, TablesAreConsistent) {
  for (int c = 0; c < 256; ++c) {
    unsigned used = 0;
    int count = 0;
    for (int q = 0; q < 16 && mc::kTriTable[c][q] >= 0; ++q, ++count) used |= 1u << mc::kTriTable[c][q];
    EXPECT_EQ(count % 3, 0) << "case " << c;
    EXPECT_EQ(used, mc::kEdgeTable[c]) << "case " << c;
  }
  for (int e = 0; e < 12; ++e) {  // kEdgeStart agrees with the edge's corners
    const auto& a = mc::kCornerOffset[mc::kEdgeCorners[e][0]];
    const auto& b = mc::kCornerOffset[mc::kEdgeCorners[e][1]];
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(mc::kEdgeStart[e][d], a[d]);
      EXPECT_EQ(b[d] - a[d], d == mc::kEdgeStart[e][3] ? 1 : 0);
    }
  }
}

TEST(MarchingCubes, SphereIsClosedAndOnTheSphere) {
  const SphereGrid s;
  const TriangleMesh mesh = marching_cubes(s.view());
  ASSERT_GT(mesh.num_triangles(), 1000);
  expect_watertight(mesh);
  ASSERT_TRUE(mesh.has_vertex_normals());
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3f p = mesh.vertices().row(v).transpose() - s.centre;
    ASSERT_NEAR(p.norm(), s.radius, 0.05f);
    ASSERT_GT(mesh.vertex_normals().row(v).dot(p.normalized()), 0.99f);
  }
  for (Eigen::Index t = 0; t < mesh.num_triangles(); ++t) {  // counter-clockwise seen from outside
    const Eigen::Vector3f a = mesh.vertices().row(mesh.triangles()(t, 0));
    const Eigen::Vector3f b = mesh.vertices().row(mesh.triangles()(t, 1));
    const Eigen::Vector3f c = mesh.vertices().row(mesh.triangles()(t, 2));
    ASSERT_GT((b - a).cross(c - a).dot(a - s.centre), 0) << "triangle " << t;
  }
  // Fixed-point storage, an offset and a spacing give the same mesh, scaled.
  std::vector<std::int16_t> fixed;
  for (float v : s.values) fixed.push_back(static_cast<std::int16_t>(std::lround(std::clamp(v, -30.f, 30.f) * 1000)));
  SdfGridView g = s.view();
  g.values_f32 = nullptr;
  g.values_i16 = fixed.data();
  g.i16_scale = 1e-3f;
  g.spacing = 0.5f;
  g.first_sample = {1, 2, 3};
  const TriangleMesh scaled = marching_cubes(g);
  ASSERT_EQ(scaled.num_vertices(), mesh.num_vertices());
  ASSERT_EQ(scaled.num_triangles(), mesh.num_triangles());
  EXPECT_EQ(scaled.triangles(), mesh.triangles());
  // int16 quantisation (1e-3) moves vertices little, except on edges nearly tangent to the surface.
  double sum = 0;
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    const float err = (scaled.vertices().row(v) - (mesh.vertices().row(v) * 0.5f + Eigen::RowVector3f(1, 2, 3))).norm();
    ASSERT_LT(err, 0.05f);
    sum += err;
  }
  EXPECT_LT(sum / mesh.num_vertices(), 1e-3);
  // Zero crossings: the same points as the mesh vertices when everything is observed.
  const PointCloud cloud = extract_zero_crossings(s.view());
  EXPECT_EQ(cloud.size(), mesh.num_vertices());
  EXPECT_TRUE(cloud.has_normals());
}

TEST(MarchingCubes, RandomFieldsAreWatertight) {
  Rng rng(7);
  std::uniform_real_distribution<float> uni(-1, 1);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Vector3i dims(11, 9, 10);
    std::vector<float> values;
    for (int k = 0; k < dims.z(); ++k)
      for (int j = 0; j < dims.y(); ++j)
        for (int i = 0; i < dims.x(); ++i) {
          const bool border = i == 0 || j == 0 || k == 0 || i == dims.x() - 1 || j == dims.y() - 1 || k == dims.z() - 1;
          values.push_back(border ? 1.0f : uni(rng));  // positive border: the surface is closed
        }
    SdfGridView g;
    g.dims = dims;
    g.values_f32 = values.data();
    const TriangleMesh mesh = marching_cubes(g);
    ASSERT_GT(mesh.num_triangles(), 50);
    expect_watertight(mesh);
  }
}

TEST(MarchingCubes, SkipsUnobservedSamples) {
  const SphereGrid s;
  std::vector<std::uint16_t> weights(s.values.size(), 1);
  // Unobserve the half x < 19: no triangle may reach there, and the mesh gets an open border.
  for (int k = 0; k < s.dims.z(); ++k)
    for (int j = 0; j < s.dims.y(); ++j)
      for (int i = 0; i < 19; ++i) weights[i + s.dims.x() * (j + s.dims.y() * k)] = 0;
  SdfGridView g = s.view();
  g.weights = weights.data();
  const TriangleMesh half = marching_cubes(g);
  const TriangleMesh full = marching_cubes(s.view());
  ASSERT_GT(half.num_triangles(), 100);
  EXPECT_LT(half.num_triangles(), full.num_triangles() * 0.7);
  EXPECT_GE(half.vertices().col(0).minCoeff(), 19.0f);
  // Bricks: flagging every brick gives the same mesh as no brick mask.
  std::vector<std::uint8_t> bricks(5 * 5 * 5, 1);
  g.brick_size = 8;
  g.bricks = bricks.data();
  EXPECT_EQ(marching_cubes(g).num_triangles(), half.num_triangles());
  // A NaN value counts as unobserved.
  std::vector<float> with_nan = s.values;
  with_nan[20 + s.dims.x() * (18 + s.dims.y() * 6)] = std::nanf("");
  SdfGridView n = s.view();
  n.values_f32 = with_nan.data();
  EXPECT_TRUE(marching_cubes(n).vertices().allFinite());
}

TEST(MarchingCubes, RejectsInconsistentViews) {
  const SphereGrid s;
  SdfGridView g = s.view();
  g.spacing = 0;
  EXPECT_THROW(marching_cubes(g), Error);
  g = s.view();
  g.values_f32 = nullptr;
  EXPECT_THROW(marching_cubes(g), Error);
  g = s.view();
  g.bricks = reinterpret_cast<const std::uint8_t*>(s.values.data());
  EXPECT_THROW(extract_zero_crossings(g), Error);
  g = SdfGridView{};
  EXPECT_TRUE(marching_cubes(g).empty());
}

}  // namespace
}  // namespace mrf3d

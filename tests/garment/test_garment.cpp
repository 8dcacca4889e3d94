// Garment module: mesh loading, grasp points, geodesic distances, the hanging simulation and the database.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numeric>

#include "mrf3d/garment/build_garment_database.h"
#include "mrf3d/garment/compute_geodesic_distances.h"
#include "mrf3d/garment/compute_grasp_points.h"
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/read_garment_mesh.h"
#include "mrf3d/garment/simplify_garment_mesh.h"
#include "mrf3d/garment/simulate_hanging_garment.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d {
namespace {
namespace fs = std::filesystem;

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

// A flat sheet in the z = 0 plane: nx × ny vertices over w × h metres, split along alternating diagonals.
TriangleMesh make_sheet(int nx, int ny, float w, float h, float x0 = 0) {
  Points3f v(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) v.row(j * nx + i) << x0 + w * i / (nx - 1), h * j / (ny - 1), 0;
  Triangles3i t(2 * (nx - 1) * (ny - 1), 3);
  int r = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      if ((i + j) % 2 == 0) {
        t.row(r++) << a, b, d;
        t.row(r++) << a, d, c;
      } else {
        t.row(r++) << a, b, c;
        t.row(r++) << b, d, c;
      }
    }
  return TriangleMesh(std::move(v), std::move(t));
}

// Corner UVs equal to (x, y) scaled by `uv_scale` (a UV map in other units than metres).
CornerUVs sheet_uvs(const TriangleMesh& m, float uv_scale) {
  CornerUVs uv(3 * m.num_triangles(), 2);
  for (Eigen::Index f = 0; f < m.num_triangles(); ++f)
    for (int k = 0; k < 3; ++k)
      uv.row(3 * f + k) << uv_scale * m.vertices()(m.triangles()(f, k), 0),
          uv_scale * m.vertices()(m.triangles()(f, k), 1);
  return uv;
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream f(p, std::ios::binary);
  f << s;
}

// ---- geodesic distances ----

TEST(GeodesicDistance, FlatSheetEqualsEuclidean) {
  const int n = sanitized() ? 13 : 31;
  const TriangleMesh sheet = make_sheet(n, n, 1.0f, 1.0f);
  const GeodesicDistances geo(sheet);
  EXPECT_EQ(geo.skipped_triangles(), 0);
  const double edge = 1.0 / (n - 1);
  for (int source : {0, (n / 2) * n + n / 2}) {
    const std::vector<double> d = geo.from(source);
    ASSERT_EQ(d.size(), static_cast<std::size_t>(n * n));
    EXPECT_NEAR(d[static_cast<std::size_t>(source)], 0.0, 1e-9);
    double worst = 0;
    for (int i = 0; i < n * n; ++i) {
      const double e = (sheet.vertices().row(i) - sheet.vertices().row(source)).cast<double>().norm();
      // Heat method on the intrinsic Delaunay mesh: within 3% of the distance plus half an edge.
      EXPECT_NEAR(d[static_cast<std::size_t>(i)], e, 0.03 * e + 0.5 * edge) << "vertex " << i;
      if (e > 0.2) worst = std::max(worst, std::abs(d[static_cast<std::size_t>(i)] - e) / e);
    }
    RecordProperty("worst_relative_error_" + std::to_string(source), std::to_string(worst));
  }
}

TEST(GeodesicDistance, OtherPartsAreUnreachableAndBadSourceThrows) {
  const TriangleMesh a = make_sheet(5, 5, 1, 1), b = make_sheet(5, 5, 1, 1, 3);  // coarse: heat method ~4% off
  Points3f v(50, 3);
  v << a.vertices(), b.vertices();
  Triangles3i t(a.num_triangles() * 2, 3);
  t << a.triangles(), (b.triangles().array() + 25).matrix();
  const GeodesicDistances geo(TriangleMesh(v, t));
  const std::vector<double> d = geo.from(0);
  EXPECT_NEAR(d[24], std::sqrt(2.0), 0.08);
  EXPECT_TRUE(std::isinf(d[25]));
  EXPECT_THROW(geo.from(50), Error);
  EXPECT_THROW(geo.from(-1), Error);
}

// ---- hanging simulation ----

TEST(HangingSimulation, PinnedSheetHangsBelowItsPin) {
  const int n = sanitized() ? 6 : 9;
  const TriangleMesh sheet = make_sheet(n, n, 0.4f, 0.4f);
  const GarmentMaterial cotton{"cotton", 0.9f, 0.2f, 0.4f, 0.3f};
  HangingSimulationOptions o;
  o.seed = 7;
  const HangingSimulationResult r = simulate_hanging_garment(sheet, 0, cotton, o);
  ASSERT_EQ(r.mesh.num_vertices(), sheet.num_vertices());
  EXPECT_LT(r.steps, o.max_steps);
  EXPECT_LT(r.final_speed, o.settle_speed);
  const Points3f& p = r.mesh.vertices();
  EXPECT_NEAR(p.row(0).norm(), 0.0f, 1e-6f);  // the pin stays at the origin
  for (Eigen::Index i = 1; i < p.rows(); ++i) EXPECT_LT(p(i, 2), p(0, 2)) << "vertex " << i << " above the pin";
  const Eigen::Vector3f com = p.colwise().mean();
  EXPECT_LT(com.z(), -0.15f);                      // a 0.4 m sheet held by a corner: its middle hangs ~0.28 m down
  EXPECT_LT(std::hypot(com.x(), com.y()), 0.03f);  // at rest, the centre of mass is under the pin
  // The cloth barely stretches: the diagonal from the pin is about its rest length.
  EXPECT_NEAR(-p(n * n - 1, 2), 0.4f * std::sqrt(2.0f), 0.12f);
}

TEST(HangingSimulation, NotSettlingWithinTheCapIsAnError) {
  const TriangleMesh sheet = make_sheet(5, 5, 0.4f, 0.4f);
  HangingSimulationOptions o;
  o.max_steps = 20;
  const GarmentMaterial m{"m", 0.9f, 0.2f, 0.4f, 0.3f};
  try {
    simulate_hanging_garment(sheet, 0, m, o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("did not settle"), std::string::npos) << e.what();
  }
  EXPECT_THROW(simulate_hanging_garment(sheet, 25, m, o), Error);
  EXPECT_THROW(simulate_hanging_garment(sheet, 0, GarmentMaterial{"bad", 0, 0, 0, 0.3f}, o), Error);
}

// ---- garment meshes ----

TEST(GarmentMesh, ScalesWeldsAndKeepsTheLargestPart) {
  // Two sheets of 1 m (in cm: 100) touching along x = 100 with duplicated seam vertices, and a small far piece.
  const TriangleMesh a = make_sheet(5, 5, 100, 100), b = make_sheet(5, 5, 100, 100, 100),
                     c = make_sheet(2, 2, 5, 5, 400);
  Points3f v(54, 3);
  v << a.vertices(), b.vertices(), c.vertices();
  Triangles3i t(a.num_triangles() * 2 + c.num_triangles(), 3);
  t << a.triangles(), (b.triangles().array() + 25).matrix(), (c.triangles().array() + 50).matrix();
  GarmentMeshOptions o;
  o.scale = 0.01;
  const GarmentMesh g = prepare_garment_mesh(TriangleMesh(v, t), CornerUVs(), o, "two.obj");
  EXPECT_EQ(g.welded_vertices, 5);  // the seam column
  EXPECT_EQ(g.parts, 2);
  EXPECT_EQ(g.mesh.num_vertices(), 45);
  EXPECT_EQ(g.mesh.num_triangles(), 64);
  EXPECT_NEAR(g.area, 2.0, 1e-4);
  EXPECT_NEAR(g.size, 2.0, 1e-5);
  EXPECT_GT(g.dropped_area_fraction, 0);
  EXPECT_LT(g.dropped_area_fraction, 0.01);
  for (Eigen::Index i = 0; i < g.mesh.num_vertices(); ++i)
    EXPECT_EQ(g.mesh.vertices().row(i), (v.row(g.file_vertex[static_cast<std::size_t>(i)]) * 0.01f));
}

TEST(GarmentMesh, BadMeshesAreRejected) {
  const fs::path dir = test::fresh_temp_dir("garment_bad_mesh");
  GarmentMeshOptions o;
  write_text(dir / "nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  write_text(dir / "nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_text(dir / "quad.obj",
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n");
  write_text(dir / "two.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 5 1 0\nf 1 2 3\nf 4 5 6\n");
  EXPECT_THROW(read_garment_mesh(dir / "nofaces.obj", o), InputError);
  EXPECT_THROW(read_garment_mesh(dir / "nan.obj", o), InputError);
  EXPECT_THROW(read_garment_mesh(dir / "missing.obj", o), Error);
  o.scale = 0.01;  // 1 cm
  try {
    read_garment_mesh(dir / "tri.obj", o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("implausible"), std::string::npos) << e.what();
    EXPECT_NE(e.source().find("tri.obj"), std::string::npos);
  }
  o.scale = 100;  // 100 m
  EXPECT_THROW(read_garment_mesh(dir / "tri.obj", o), InputError);
  o.scale = -1;
  EXPECT_THROW(read_garment_mesh(dir / "tri.obj", o), InputError);
  o.scale = std::nan("");
  EXPECT_THROW(read_garment_mesh(dir / "tri.obj", o), InputError);
  o.scale = 1;
  EXPECT_THROW(read_garment_mesh(dir / "two.obj", o), InputError);  // two equal parts: an unsewn pattern
  // A quad with UVs: triangulated, UVs kept per corner.
  const GarmentMesh q = read_garment_mesh(dir / "quad.obj", o);
  EXPECT_EQ(q.mesh.num_triangles(), 2);
  ASSERT_EQ(q.corner_uv.rows(), 6);
  EXPECT_EQ(q.corner_uv.row(4), Eigen::RowVector2f(1, 1));
}

// ---- grasp points ----

TEST(GraspPoints, EvenGridOnAFlatSheetInPhysicalSize) {
  GarmentMesh g;
  g.mesh = make_sheet(41, 21, 1.0f, 0.5f);
  g.corner_uv = sheet_uvs(g.mesh, 7.0f);  // UV units are not metres: rescaled by area
  GraspPointOptions o;
  o.spacing = 0.1;
  o.symmetry = GraspSymmetry::none;
  const GraspPointResult r = compute_grasp_points(g, o);
  EXPECT_EQ(r.uv_source, "file");
  EXPECT_EQ(r.charts, 1);
  EXPECT_EQ(r.points.size(), 10u * 5u);  // nodes 0.1 m apart centred on the 1 × 0.5 m box, all on vertices
  for (const GraspPoint& p : r.points) {
    EXPECT_LT(std::abs(std::remainder(p.position.x() - 0.05f, 0.1f)), 1e-4f);
    EXPECT_LT(std::abs(std::remainder(p.position.y() - 0.05f, 0.1f)), 1e-4f);
  }
  for (const GraspPoint& p : r.points) EXPECT_EQ(p.position, g.mesh.vertices().row(p.vertex).transpose());
}

TEST(GraspPoints, ArapWithoutUVsAndQuarterSymmetry) {
  GarmentMesh g;
  g.mesh = make_sheet(21, 21, 0.6f, 0.6f);
  GraspPointOptions o;
  o.spacing = 0.1;
  o.symmetry = GraspSymmetry::none;
  const GraspPointResult all = compute_grasp_points(g, o);
  EXPECT_EQ(all.uv_source, "arap");
  EXPECT_NEAR(static_cast<double>(all.points.size()), 36.0, 8.0);  // 0.36 m² at 0.1 m
  // Quarter: in the sheet (x, y) only x has a mirror plane in the quarter rule (z is flat: all on the plane).
  o.symmetry = GraspSymmetry::quarter;
  const GraspPointResult q = compute_grasp_points(g, o);
  EXPECT_LT(q.points.size(), all.points.size());
  for (const GraspPoint& p : q.points) EXPECT_GE(p.position.x(), q.centre.x() - 0.1f / 4);
}

TEST(GraspPoints, SnugGarmentsAreEvenAndNearTheSeedCount) {
  const fs::path file = test::shared_data() / "garments/snug/assets/meshes/shorts.obj";
  if (!fs::exists(file)) GTEST_SKIP() << "no " << file;
  const GarmentMesh g = read_garment_mesh(file, GarmentMeshOptions{});
  EXPECT_EQ(g.parts, 1);
  ASSERT_GT(g.corner_uv.rows(), 0);
  GraspPointOptions o;
  o.spacing = 0.05;
  o.symmetry = GraspSymmetry::none;
  const GraspPointResult all = compute_grasp_points(g, o);
  o.symmetry = GraspSymmetry::quarter;
  const GraspPointResult q = compute_grasp_points(g, o);
  EXPECT_EQ(all.uv_source, "file");
  // The seed keeps 68 of 200-240 points per garment; shorts are the smallest of its garments.
  EXPECT_GE(q.points.size(), 20u);
  EXPECT_LE(q.points.size(), 140u);
  EXPECT_NEAR(static_cast<double>(all.points.size()) / q.points.size(), 4.0, 1.5);
  // On the mesh: every point is a mesh vertex, distinct.
  std::vector<int> vs;
  for (const GraspPoint& p : all.points) {
    ASSERT_GE(p.vertex, 0);
    ASSERT_LT(p.vertex, g.mesh.num_vertices());
    EXPECT_EQ(p.position, g.mesh.vertices().row(p.vertex).transpose());
    vs.push_back(p.vertex);
  }
  std::sort(vs.begin(), vs.end());
  EXPECT_EQ(std::adjacent_find(vs.begin(), vs.end()), vs.end());
  // Evenly spaced: each point's nearest other point is about one spacing away (seams and folds make it shorter).
  Points3f pts(static_cast<Eigen::Index>(all.points.size()), 3);
  for (std::size_t i = 0; i < all.points.size(); ++i)
    pts.row(static_cast<Eigen::Index>(i)) = all.points[i].position.transpose();
  const KdTree3f tree(pts);
  std::vector<float> nn;
  for (Eigen::Index i = 0; i < pts.rows(); ++i) {
    int idx[2];
    float d2[2];
    tree.knn(pts.row(i).transpose(), 2, idx, d2);
    nn.push_back(std::sqrt(d2[1]));
  }
  std::sort(nn.begin(), nn.end());
  const float median = nn[nn.size() / 2];
  EXPECT_GT(median, 0.6f * 0.05f);
  EXPECT_LT(median, 1.3f * 0.05f);
  EXPECT_LT(nn.back(), 3.0f * 0.05f);  // no holes: nobody is far from every other point
}

// ---- database ----

GarmentDatabase small_database() {
  const TriangleMesh rest = make_sheet(4, 4, 0.3f, 0.3f);
  std::vector<GraspPoint> gps{{0, rest.vertices().row(0).transpose(), Eigen::Vector2f(0, 0), 0},
                              {5, rest.vertices().row(5).transpose(), Eigen::Vector2f(0.1f, 0.1f), 0}};
  GarmentDatabase db("sheet", "towel", rest, gps);
  for (int g = 0; g < 2; ++g)
    for (const GarmentMaterial& m : default_garment_materials()) {
      GarmentDatabaseEntry e;
      e.garment = "sheet";
      e.category = "towel";
      e.grasp_index = g;
      e.grasp_vertex = gps[static_cast<std::size_t>(g)].vertex;
      e.material = m;
      Points3f v = rest.vertices();
      v.col(2).array() -= static_cast<float>(g + 1) * m.mass_per_area;
      e.hanging_mesh = TriangleMesh(v, rest.triangles());
      e.settle_steps = 100 + g;
      e.seconds = 0.5;
      db.add(std::move(e));
    }
  return db;
}

TEST(GarmentDatabase, SaveLoadRoundTrip) {
  const fs::path dir = test::fresh_temp_dir("garment_db_roundtrip") / "db";
  const GarmentDatabase db = small_database();
  db.save(dir);
  const GarmentDatabase back = GarmentDatabase::load(dir);
  EXPECT_EQ(back.garment(), "sheet");
  EXPECT_EQ(back.category(), "towel");
  ASSERT_EQ(back.size(), db.size());
  ASSERT_EQ(back.grasp_points().size(), 2u);
  EXPECT_EQ(back.grasp_points()[1].vertex, 5);
  EXPECT_EQ(back.grasp_points()[1].uv, Eigen::Vector2f(0.1f, 0.1f));
  EXPECT_EQ(back.rest_mesh().vertices(), db.rest_mesh().vertices());
  for (std::size_t i = 0; i < db.size(); ++i) {
    const auto& a = db.entries()[i];
    const auto& b = back.entries()[i];
    EXPECT_EQ(a.grasp_index, b.grasp_index);
    EXPECT_EQ(a.grasp_vertex, b.grasp_vertex);
    EXPECT_EQ(a.material.name, b.material.name);
    EXPECT_EQ(a.material.bending_stiffness, b.material.bending_stiffness);
    EXPECT_EQ(a.settle_steps, b.settle_steps);
    EXPECT_EQ(a.hanging_mesh.vertices(), b.hanging_mesh.vertices());
    EXPECT_EQ(a.hanging_mesh.triangles(), b.hanging_mesh.triangles());
  }
  EXPECT_TRUE(back.find(1, "stiff").has_value());
  EXPECT_FALSE(back.find(2, "stiff").has_value());
  GarmentDatabase dup = small_database();
  EXPECT_THROW(dup.add(db.entries()[0]), Error);  // (grasp, material) already present
}

TEST(GarmentDatabase, OtherVersionAndTruncatedFilesAreRejected) {
  const fs::path dir = test::fresh_temp_dir("garment_db_bad") / "db";
  small_database().save(dir);
  const fs::path index = dir / "garment_db.json";
  std::string text;
  {
    std::ifstream f(index);
    text.assign(std::istreambuf_iterator<char>(f), {});
  }
  const std::string key = "\"version\": 1";
  ASSERT_NE(text.find(key), std::string::npos);
  std::string other = text;
  other.replace(other.find(key), key.size(), "\"version\": 2");
  write_text(index, other);
  try {
    GarmentDatabase::load(dir);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("version 2"), std::string::npos) << e.what();
  }
  write_text(index, text.substr(0, text.size() / 2));  // truncated index
  EXPECT_THROW(GarmentDatabase::load(dir), InputError);
  write_text(index, text);
  EXPECT_NO_THROW(GarmentDatabase::load(dir));
  const fs::path entry = dir / "entries/g0001_soft.ply";
  ASSERT_TRUE(fs::exists(entry));
  fs::resize_file(entry, fs::file_size(entry) - 20);  // truncated entry
  try {
    GarmentDatabase::load(dir);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("g0001_soft.ply"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GarmentDatabase::load(dir / "nothing"), InputError);
}

TEST(GarmentDatabase, BuildSimulatesResumesAndRefusesAnotherGarment) {
  const fs::path dir = test::fresh_temp_dir("garment_db_build") / "db";
  const TriangleMesh rest = make_sheet(6, 6, 0.3f, 0.3f);
  GarmentMesh g;
  g.mesh = rest;
  GraspPointOptions go;
  go.spacing = 0.15;
  go.symmetry = GraspSymmetry::none;
  g.corner_uv = sheet_uvs(rest, 1.0f);
  const GraspPointResult gp = compute_grasp_points(g, go);
  ASSERT_EQ(gp.points.size(), 4u);
  GarmentDatabaseOptions o;
  o.garment = "sheet";
  o.category = "towel";
  o.materials = parse_garment_materials("soft,stiff");
  o.limit = 3;
  const GarmentDatabaseReport r1 = build_garment_database(rest, gp.points, o, dir);
  EXPECT_EQ(r1.entries_total, 8);
  EXPECT_EQ(r1.simulated, 3);
  EXPECT_EQ(r1.failed, 0);
  EXPECT_GT(r1.mean_steps, 0);
  EXPECT_EQ(GarmentDatabase::load(dir).size(), 3u);
  o.limit = 0;
  const GarmentDatabaseReport r2 = build_garment_database(rest, gp.points, o, dir);
  EXPECT_EQ(r2.already_present, 3);
  EXPECT_EQ(r2.simulated, 5);
  const GarmentDatabase db = GarmentDatabase::load(dir);
  ASSERT_EQ(db.size(), 8u);
  for (const GarmentDatabaseEntry& e : db.entries()) {
    // The held vertex is at the origin and the garment hangs below it.
    EXPECT_NEAR(e.hanging_mesh.vertices().row(e.grasp_vertex).norm(), 0.0f, 1e-6f);
    EXPECT_LT(e.hanging_mesh.vertices().col(2).mean(), -0.05f);
  }
  o.garment = "other";
  EXPECT_THROW(build_garment_database(rest, gp.points, o, dir), InputError);
  EXPECT_THROW(parse_garment_materials("silk"), UsageError);
  EXPECT_THROW(parse_garment_materials("a:1:0.1:0.2"), UsageError);
  EXPECT_EQ(parse_garment_materials("a:1:0.1:0.2:0.3:0.1")[0].damping, 0.1f);
}

TEST(GarmentDatabase, CoarsensLargeMeshesWithAMapToTheRestMesh) {
  const TriangleMesh rest = make_sheet(30, 30, 0.5f, 0.5f);
  const SimplifiedMesh s = simplify_garment_mesh(rest, 300);
  EXPECT_LE(s.mesh.num_vertices(), 330);
  EXPECT_GE(s.mesh.num_vertices(), 150);
  ASSERT_EQ(static_cast<Eigen::Index>(s.to_rest.size()), s.mesh.num_vertices());
  for (std::size_t i = 0; i < s.to_rest.size(); ++i)
    EXPECT_LT((s.mesh.vertices().row(static_cast<Eigen::Index>(i)) - rest.vertices().row(s.to_rest[i])).norm(), 0.02f);
}

// ---- CLI ----

TEST(GarmentCli, GraspPointsAndBadScale) {
  const fs::path dir = test::fresh_temp_dir("garment_cli");
  write_text(dir / "quad.obj",
             "v 0 0 0\nv 50 0 0\nv 50 50 0\nv 0 50 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n");
  const auto ok = test::run_cli({"garment", "grasp-points", "--mesh", (dir / "quad.obj").string(), "--scale", "0.01",
                                 "--spacing", "0.1", "--symmetry", "none", "--out", (dir / "p.json").string(), "--ply",
                                 (dir / "marked.ply").string(), "--json"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  EXPECT_NE(ok.out.find("\"grasp_points\": 4"), std::string::npos) << ok.out;  // 25 nodes, 4 vertices
  EXPECT_TRUE(fs::exists(dir / "p.json"));
  EXPECT_TRUE(fs::exists(dir / "marked.ply"));
  const auto bad = test::run_cli({"garment", "simulate", "--mesh", (dir / "quad.obj").string(), "--scale", "0.0001",
                                  "--category", "towel", "--out", (dir / "db").string()});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("implausible"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "db"));
}

}  // namespace
}  // namespace mrf3d

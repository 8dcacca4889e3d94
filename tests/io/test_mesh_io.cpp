#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <limits>

#include "io_test_util.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {

// A tetrahedron with awkward float coordinates; vertices appear in index order in its triangles (so STL's
// first-appearance vertex merging reproduces the same order).
TriangleMesh tetrahedron(bool attributes) {
  Points3f v(4, 3);
  v << 0.1f, -0.2f, 1.0f / 3.0f, 1e-7f, 2.5f, -3.75f, 123456.789f, 0.0f, 1.0f, -1.5f, 3.1415927f, 2.0f / 7.0f;
  Triangles3i t(4, 3);
  t << 0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2;
  TriangleMesh m(v, t);
  if (attributes) {
    Points3f n(4, 3);
    n << 0, 0, 1, 0.6f, 0.8f, 0, -1, 0, 0, 0.267261f, 0.534522f, 0.801784f;
    Colors3u8 c(4, 3);
    c << 0, 1, 2, 255, 254, 128, 7, 77, 177, 250, 0, 33;
    m.set_vertex_normals(n);
    m.set_vertex_colors(c);
  }
  return m;
}

void expect_same(const TriangleMesh& a, const TriangleMesh& b, bool attributes) {
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.num_triangles(), b.num_triangles());
  EXPECT_EQ(a.vertices(), b.vertices());
  EXPECT_EQ(a.triangles(), b.triangles());
  if (attributes) {
    ASSERT_TRUE(b.has_vertex_normals());
    ASSERT_TRUE(b.has_vertex_colors());
    EXPECT_EQ(a.vertex_normals(), b.vertex_normals());
    EXPECT_EQ(a.vertex_colors(), b.vertex_colors());
  }
}

}  // namespace

TEST(MeshIo, RoundTripEveryFormat) {
  const fs::path dir = fresh_temp_dir("mesh_round_trip");
  const TriangleMesh m = tetrahedron(true);
  struct Case {
    const char* name;
    bool ascii;
    bool attributes;
  };
  for (const Case& c : {Case{"a.ply", false, true}, Case{"b.ply", true, true}, Case{"c.obj", false, true},
                        Case{"d.off", false, true}, Case{"e.stl", false, false}, Case{"F.PLY", false, true}}) {
    SCOPED_TRACE(c.name);
    write_triangle_mesh(dir / c.name, m, c.ascii);
    expect_same(m, read_triangle_mesh(dir / c.name), c.attributes);
  }
  // Without attributes the readers do not invent any.
  const TriangleMesh plain = tetrahedron(false);
  for (const char* name : {"p.ply", "p.obj", "p.off"}) {
    write_triangle_mesh(dir / name, plain);
    const TriangleMesh r = read_triangle_mesh(dir / name);
    EXPECT_FALSE(r.has_vertex_normals()) << name;
    EXPECT_FALSE(r.has_vertex_colors()) << name;
  }
  EXPECT_NE(read_bytes(dir / "b.ply").find("format ascii 1.0"), std::string::npos);
  EXPECT_NE(read_bytes(dir / "a.ply").find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_EQ(read_bytes(dir / "e.stl").size(), 84u + 50u * 4u);
  EXPECT_THROW(write_triangle_mesh(dir / "x.xyz", m), Error);
  fs::remove_all(dir);
}

TEST(MeshIo, PlyBigEndianAndAllScalarTypes) {
  // Vertex properties of every type (and alias); an unknown element before the faces; a uint list count.
  auto build = [](bool big) {
    std::string s = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\ncomment types\nelement vertex 3\n"
                    "property double x\nproperty float32 y\nproperty int16 z\n"
                    "property char c0\nproperty uint8 c1\nproperty ushort c2\nproperty uint c3\nproperty int32 c4\n"
                    "property list uchar float extra\n"
                    "element edge 1\nproperty int a\nproperty int b\n"
                    "element face 1\nproperty uint8 flags\nproperty list uint32 uint16 vertex_index\nend_header\n";
    for (int i = 0; i < 3; ++i) {
      put<double>(s, 0.5 + i, big);
      put<float>(s, -1.25f * static_cast<float>(i), big);
      put<std::int16_t>(s, static_cast<std::int16_t>(-300 + i), big);
      put<std::int8_t>(s, -1, big);
      put<std::uint8_t>(s, 200, big);
      put<std::uint16_t>(s, 60000, big);
      put<std::uint32_t>(s, 4000000000u, big);
      put<std::int32_t>(s, -5, big);
      put<std::uint8_t>(s, 2, big);
      put<float>(s, 1.0f, big);
      put<float>(s, 2.0f, big);
    }
    put<std::int32_t>(s, 0, big);
    put<std::int32_t>(s, 1, big);
    put<std::uint8_t>(s, 9, big);
    put<std::uint32_t>(s, 3, big);
    for (std::uint16_t k : {2, 1, 0}) put<std::uint16_t>(s, k, big);
    return s;
  };
  for (bool big : {false, true}) {
    SCOPED_TRACE(big ? "big endian" : "little endian");
    const TriangleMesh m = parse_triangle_mesh(build(big), "ply", "types.ply");
    ASSERT_EQ(m.num_vertices(), 3);
    ASSERT_EQ(m.num_triangles(), 1);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(m.vertices()(i, 0), 0.5f + static_cast<float>(i));
      EXPECT_EQ(m.vertices()(i, 1), -1.25f * static_cast<float>(i));
      EXPECT_EQ(m.vertices()(i, 2), static_cast<float>(-300 + i));
    }
    EXPECT_EQ(m.triangles()(0, 0), 2);
    EXPECT_EQ(m.triangles()(0, 2), 0);
  }
}

TEST(MeshIo, PlyAsciiPolygonsAreTriangulatedAsFans) {
  const std::string ply =
      "ply\r\nformat ascii 1.0\r\nelement vertex 5\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
      "element face 2\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0 0 0 255 0 0\r\n1 0 0 0 255 0\r\n1 1 0 0 0 255\r\n0 1 0 1 2 3\r\n0.5 2 0 4 5 6\r\n"
      "5 0 1 2 4 3\r\n3 0 2 3\r\n";
  const TriangleMesh m = parse_triangle_mesh(ply, "ply", "poly.ply");
  ASSERT_EQ(m.num_triangles(), 4);  // pentagon -> 3, triangle -> 1
  Triangles3i want(4, 3);
  want << 0, 1, 2, 0, 2, 4, 0, 4, 3, 0, 2, 3;
  EXPECT_EQ(m.triangles(), want);
  ASSERT_TRUE(m.has_vertex_colors());
  EXPECT_EQ(m.vertex_colors()(2, 2), 255);
  EXPECT_EQ(m.vertex_colors()(4, 1), 5);
}

TEST(MeshIo, ObjIndexFormsNegativeIndicesAndSkippedKeywords) {
  const std::string obj =
      "# comment\nmtllib a.mtl\no thing\ng group\ns 1\nusemtl red\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
      "vt 0 0\nvt 1 0\nvn 0 0 1\n"
      "f 1 2 3\n"
      "f 1/1 3/2 4/1\n"
      "f -4/1/1 -3/2/1 -2/1/1 -1/2/1\n"  // a quad with negative indices: fan (0,1,2), (0,2,3)
      "f 2//1 3//1 4//1  # trailing comment\n"
      "l 1 2\n";
  const TriangleMesh m = parse_triangle_mesh(obj, "obj", "forms.obj");
  ASSERT_EQ(m.num_vertices(), 4);
  Triangles3i want(5, 3);
  want << 0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 3, 1, 2, 3;
  EXPECT_EQ(m.triangles(), want);
  EXPECT_FALSE(m.has_vertex_normals());  // not every corner names a normal
  // Negative indices are relative to the vertices defined so far.
  const TriangleMesh r =
      parse_triangle_mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -1 -3 -2\n", "obj", "r");
  ASSERT_EQ(r.num_triangles(), 2);
  EXPECT_EQ(r.triangles()(1, 0), 3);
  EXPECT_EQ(r.triangles()(1, 1), 1);
}

TEST(MeshIo, OffVariantsCommentsAndPolygons) {
  const std::string off =
      "# a comment before the header\nOFF\n# counts next\n4 2 0\n"
      "0 0 0\n1 0 0  # trailing\n1 1 0\n\n0 1 0\n4 0 1 2 3 255 0 0\n3 0 1 3\n";
  const TriangleMesh m = parse_triangle_mesh(off, "off", "q.off");
  EXPECT_EQ(m.num_vertices(), 4);
  EXPECT_EQ(m.num_triangles(), 3);
  const TriangleMesh c = parse_triangle_mesh(
      "COFF 3 1 0\n0 0 0 255 0 0 255\n1 0 0 0.0 1.0 0.5 1.0\n0 1 0 1 2 3 4\n3 0 1 2\n", "off", "c.off");
  ASSERT_TRUE(c.has_vertex_colors());
  EXPECT_EQ(c.vertex_colors()(0, 0), 255);
  EXPECT_EQ(c.vertex_colors()(1, 1), 255);  // float colours in [0,1]
  EXPECT_EQ(c.vertex_colors()(1, 2), 128);
  EXPECT_EQ(c.vertex_colors()(2, 2), 3);
  const TriangleMesh n =
      parse_triangle_mesh("NOFF\n3 1\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 -1\n3 0 1 2\n", "off", "n");
  ASSERT_TRUE(n.has_vertex_normals());
  EXPECT_EQ(n.vertex_normals()(2, 2), -1.0f);
}

TEST(MeshIo, StlAsciiAndBinaryMergeCoincidentVertices) {
  const std::string ascii =
      "solid square\n"
      "  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n      vertex 1 0 0\n      vertex 1 1 0\n"
      "    endloop\n  endfacet\n"
      "  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n      vertex 1 1 0\n      vertex -0 1 0\n"
      "    endloop\n  endfacet\nendsolid square\n";
  const TriangleMesh a = parse_triangle_mesh(ascii, "stl", "square.stl");
  EXPECT_EQ(a.num_vertices(), 4);
  EXPECT_EQ(a.num_triangles(), 2);
  // Binary, with a header that starts with "solid" (detected by size, not by the header).
  std::string bin = "solid but actually binary";
  bin.resize(80, ' ');
  put<std::uint32_t>(bin, 2);
  const float tris[2][9] = {{0, 0, 0, 1, 0, 0, 1, 1, 0}, {0, 0, 0, 1, 1, 0, 0, 1, 0}};
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) put<float>(bin, k == 2 ? 1.0f : 0.0f);
    for (float f : t) put<float>(bin, f);
    put<std::uint16_t>(bin, 0);
  }
  const TriangleMesh b = parse_triangle_mesh(bin, "stl", "square_bin.stl");
  EXPECT_EQ(b.num_vertices(), 4);
  EXPECT_EQ(b.triangles(), a.triangles());
  EXPECT_EQ(b.vertices(), a.vertices());
}

TEST(MeshIo, MalformedInputsNameFileAndPosition) {
  const fs::path dir = fresh_temp_dir("mesh_malformed");
  const std::string head =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  std::string body;
  for (int i = 0; i < 9; ++i) put<float>(body, static_cast<float>(i));
  // Truncated binary PLY: the face list is cut short.
  std::string face;
  put<std::uint8_t>(face, 3);
  put<std::int32_t>(face, 0);
  const fs::path trunc = write_text(dir, "trunc.ply", head + body + face);
  expect_input_error([&] { read_triangle_mesh(trunc); }, {trunc.string(), "byte ", "truncated"});
  // Index out of range.
  std::string bad_face;
  put<std::uint8_t>(bad_face, 3);
  for (int k : {0, 1, 3}) put<std::int32_t>(bad_face, k);
  expect_input_error([&] { parse_triangle_mesh(head + body + bad_face, "ply", "idx.ply"); },
                     {"idx.ply: byte ", "index 3 out of range"});
  // A hostile header: billions of vertices in a tiny file are refused before any allocation.
  expect_input_error(
      [&] {
        parse_triangle_mesh(
            "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n",
            "ply", "huge.ply");
      },
      {"huge.ply", "4000000000"});
  // Ascii PLY: a non-numeric token, and a NaN coordinate.
  const std::string ahead =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  expect_input_error([&] { parse_triangle_mesh(ahead + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", "ply", "a.ply"); },
                     {"a.ply: line 11", "not a number", "'zero'"});
  expect_input_error([&] { parse_triangle_mesh(ahead + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", "ply", "n.ply"); },
                     {"n.ply: line 11", "vertex 1", "non-finite"});
  expect_input_error([&] { parse_triangle_mesh("plx\n", "ply", "m.ply"); }, {"m.ply: line 1", "not a PLY"});
  // OBJ.
  const fs::path obj = write_text(dir, "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
  expect_input_error([&] { read_triangle_mesh(obj); }, {obj.string(), "line 3", "out of range"});
  expect_input_error([&] { parse_triangle_mesh("v 0 0 0\nv 1 x 0\n", "obj", "x.obj"); },
                     {"x.obj: line 2", "not a number"});
  expect_input_error([&] { parse_triangle_mesh("v 0 0 0\nv 1 inf 0\n", "obj", "i.obj"); },
                     {"i.obj: line 2", "non-finite"});
  expect_input_error([&] { parse_triangle_mesh("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 0 2\n", "obj", "z.obj"); },
                     {"z.obj: line 4"});
  expect_input_error([&] { parse_triangle_mesh("v 0 0 0\n", "obj", "empty.obj"); }, {"empty.obj", "no triangles"});
  // OFF: fewer vertices than declared; a bad face index.
  expect_input_error([&] { parse_triangle_mesh("OFF\n3 1 0\n0 0 0\n1 0 0\n", "off", "t.off"); }, {"t.off", "line "});
  expect_input_error([&] { parse_triangle_mesh("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "off", "f.off"); },
                     {"f.off: line 6", "out of range"});
  expect_input_error([&] { parse_triangle_mesh("OFF\n99999999 1 0\n0 0 0\n", "off", "h.off"); },
                     {"h.off: line 2", "declares"});
  // STL: a binary file whose triangle count does not match its size.
  std::string stl(80, ' ');
  put<std::uint32_t>(stl, 1000);
  stl += std::string(50, '\0');
  expect_input_error([&] { parse_triangle_mesh(stl, "stl", "s.stl"); }, {"s.stl: byte 80", "1000 triangles"});
  expect_input_error(
      [&] { parse_triangle_mesh("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n", "stl", "a.stl"); },
      {"a.stl: line "});
  // Unknown extension and missing file.
  expect_input_error([&] { read_triangle_mesh(dir / "mesh.xyz"); }, {"mesh.xyz", "extension"});
  expect_input_error([&] { read_triangle_mesh(dir / "missing.ply"); }, {"missing.ply", "cannot open"});
  fs::remove_all(dir);
}

TEST(MeshIo, RealShapeDatabaseObjs) {
  // SOURCES.md: 240 OBJ models in 20 classes, 36-14,822 vertices and 56-23,060 faces per model.
  const fs::path root = shared_data() / "meshes" / "shapedb_infomr";
  if (!fs::is_directory(root)) GTEST_SKIP() << "no shared data at " << root;
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.path().extension() == ".obj") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files.size(), 240u);
  const std::size_t step = sanitized() ? 12 : 1;
  Eigen::Index vmin = 1 << 30, vmax = 0, fmin = 1 << 30, fmax = 0;
  for (std::size_t i = 0; i < files.size(); i += step) {
    const TriangleMesh m = read_triangle_mesh(files[i]);
    vmin = std::min(vmin, m.num_vertices());
    vmax = std::max(vmax, m.num_vertices());
    fmin = std::min(fmin, m.num_triangles());
    fmax = std::max(fmax, m.num_triangles());
  }
  EXPECT_GE(vmin, 36);
  EXPECT_LE(vmax, 14822);
  EXPECT_GE(fmin, 56);
  EXPECT_LE(fmax, 23060);
  if (step == 1) {
    EXPECT_EQ(vmin, 36);
    EXPECT_EQ(vmax, 14822);
    EXPECT_EQ(fmin, 56);
    EXPECT_EQ(fmax, 23060);
  }
}

TEST(MeshIo, RealBinaryPlyMeshesWithNormalsAndColours) {
  // SOURCES.md: camera.ply 45,383 v / 89,754 f, milk.ply 35,960 v / 71,396 f, binary, normals + RGB.
  const fs::path dir = shared_data() / "meshes" / "good_descriptor" / "point_cloud";
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no shared data";
  const TriangleMesh cam = read_triangle_mesh(dir / "camera.ply");
  EXPECT_EQ(cam.num_vertices(), 45383);
  EXPECT_EQ(cam.num_triangles(), 89754);
  const TriangleMesh milk = read_triangle_mesh(dir / "milk.ply");
  EXPECT_EQ(milk.num_vertices(), 35960);
  EXPECT_EQ(milk.num_triangles(), 71396);
  ASSERT_TRUE(milk.has_vertex_normals());
  ASSERT_TRUE(milk.has_vertex_colors());
  // The stored normals are unit vectors.
  const Eigen::VectorXf len = milk.vertex_normals().rowwise().norm();
  EXPECT_NEAR(len.minCoeff(), 1.0f, 1e-3f);
  EXPECT_NEAR(len.maxCoeff(), 1.0f, 1e-3f);
  // Writing and reading back through every format keeps the geometry.
  const fs::path tmp = fresh_temp_dir("real_ply");
  for (const char* name : {"m.ply", "m.obj", "m.off"}) {
    write_triangle_mesh(tmp / name, milk);
    const TriangleMesh r = read_triangle_mesh(tmp / name);
    EXPECT_EQ(r.vertices(), milk.vertices()) << name;
    EXPECT_EQ(r.triangles(), milk.triangles()) << name;
    EXPECT_EQ(r.vertex_colors(), milk.vertex_colors()) << name;
  }
  fs::remove_all(tmp);
}

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "io_test_util.h"
#include "mrf3d/io/read_point_cloud.h"
#include "mrf3d/io/write_point_cloud.h"
#include "mrf3d/util/random.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {

PointCloud random_cloud(int n, bool normals, bool colors, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::uniform_int_distribution<int> b(0, 255);
  Points3f p(n, 3), nr(n, 3);
  Colors3u8 c(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      p(i, k) = u(rng);
      nr(i, k) = u(rng);
      c(i, k) = static_cast<std::uint8_t>(b(rng));
    }
    nr.row(i).normalize();
  }
  PointCloud cloud(p);
  if (normals) cloud.set_normals(nr);
  if (colors) cloud.set_colors(c);
  return cloud;
}

void expect_same(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.points(), b.points());
  ASSERT_EQ(a.has_normals(), b.has_normals());
  ASSERT_EQ(a.has_colors(), b.has_colors());
  if (a.has_normals()) {
    EXPECT_EQ(a.normals(), b.normals());
  }
  if (a.has_colors()) {
    EXPECT_EQ(a.colors(), b.colors());
  }
}

}  // namespace

TEST(PointCloudIo, RoundTripEveryFormat) {
  const fs::path dir = fresh_temp_dir("cloud_round_trip");
  int i = 0;
  for (bool normals : {false, true})
    for (bool colors : {false, true}) {
      const PointCloud c = random_cloud(500, normals, colors, 7 + i++);
      struct Case {
        const char* name;
        bool ascii, compressed;
      };
      for (const Case& k : {Case{"a.ply", false, false}, Case{"b.ply", true, false}, Case{"c.pcd", false, false},
                            Case{"d.pcd", true, false}, Case{"e.pcd", false, true}, Case{"F.PCD", false, true}}) {
        SCOPED_TRACE(std::string(k.name) + (normals ? " normals" : "") + (colors ? " colours" : ""));
        write_point_cloud(dir / k.name, c, k.ascii, k.compressed);
        expect_same(c, read_point_cloud(dir / k.name));
      }
    }
  EXPECT_NE(read_bytes(dir / "e.pcd").find("DATA binary_compressed\n"), std::string::npos);
  EXPECT_NE(read_bytes(dir / "d.pcd").find("DATA ascii\n"), std::string::npos);
  EXPECT_THROW(write_point_cloud(dir / "x.las", random_cloud(3, false, false, 1)), Error);
  fs::remove_all(dir);
}

TEST(PointCloudIo, PcdFieldsPaddingPackedRgbAndNaNPoints) {
  // An unknown field with COUNT 3, a '_' padding field, rgb packed into a float, a NaN point to drop.
  const std::uint32_t packed = (10u << 16) | (20u << 8) | 30u;
  float packed_f;
  std::memcpy(&packed_f, &packed, 4);
  std::string head =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z hist _ rgb\nSIZE 4 4 4 4 1 4\nTYPE F F F F U F\nCOUNT 1 1 1 3 1 1\n"
      "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA binary\n";
  std::string body;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float xyz[3][3] = {{1, 2, 3}, {nan, nan, nan}, {4, 5, 6}};
  for (const auto& p : xyz) {
    for (float f : p) put<float>(body, f);
    for (int k = 0; k < 3; ++k) put<float>(body, 9.0f);
    put<std::uint8_t>(body, 0);
    put<float>(body, packed_f);
  }
  const PointCloud c = parse_point_cloud(head + body, "pcd", "f.pcd");
  ASSERT_EQ(c.size(), 2);
  EXPECT_EQ(c.points()(1, 0), 4.0f);
  ASSERT_TRUE(c.has_colors());
  EXPECT_EQ(c.colors()(0, 0), 10);
  EXPECT_EQ(c.colors()(1, 2), 30);
  EXPECT_FALSE(c.has_normals());
  // The same in ascii, with "nan" spelled out and rgba as an integer.
  const std::string ascii =
      "VERSION .7\nFIELDS x y z hist rgba\nSIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 2 1\nWIDTH 3\nHEIGHT 1\n"
      "POINTS 3\nDATA ascii\n1 2 3 0 0 " +
      std::to_string(packed) + "\nnan nan nan 0 0 0\n4 5 6 7 8 " + std::to_string(packed) + "\n";
  const PointCloud a = parse_point_cloud(ascii, "pcd", "a.pcd");
  ASSERT_EQ(a.size(), 2);
  EXPECT_EQ(a.colors(), c.colors());
  EXPECT_EQ(a.points(), c.points());
}

TEST(PointCloudIo, PlyCloudIgnoresFacesAndDropsNaN) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0 0 0 1\nnan 0 0 0 0 1\n1 1 1 0 1 0\n3 0 1 2\n";
  const PointCloud c = parse_point_cloud(ply, "ply", "c.ply");
  ASSERT_EQ(c.size(), 2);
  ASSERT_TRUE(c.has_normals());
  EXPECT_EQ(c.normals()(1, 1), 1.0f);
  expect_input_error(
      [&] {
        parse_point_cloud(
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "property float z\nend_header\nnan 1 1\n",
            "ply", "nan.ply");
      },
      {"nan.ply", "no point has finite coordinates"});
}

TEST(PointCloudIo, MalformedPcdNamesFileAndPosition) {
  const fs::path dir = fresh_temp_dir("cloud_malformed");
  const std::string head =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\n"
      "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\n";
  std::string body;
  for (int i = 0; i < 10; ++i) put<float>(body, 1.0f);  // 40 of the 48 bytes
  const fs::path trunc = write_text(dir, "trunc.pcd", head + "DATA binary\n" + body);
  expect_input_error([&] { read_point_cloud(trunc); }, {trunc.string(), "byte ", "4 points", "40 bytes"});
  expect_input_error([&] { parse_point_cloud(head + "DATA ascii\n1 2 3\n4 5 six\n7 8 9\n1 1 1\n", "pcd", "a.pcd"); },
                     {"a.pcd: line 12", "not a number", "'six'"});
  expect_input_error([&] { parse_point_cloud(head + "DATA ascii\n1 2 3\n4 5\n1 1 1\n1 1 1\n1 1 1\n", "pcd", "b.pcd"); },
                     {"b.pcd: line 12", "2 values, expected 3"});
  expect_input_error(
      [&] { parse_point_cloud("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n0 0 0\n", "pcd", "h.pcd"); },
      {"h.pcd: header", "SIZE"});
  expect_input_error(
      [&] { parse_point_cloud("FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nDATA ascii\n0 0\n", "pcd", "xy.pcd"); },
      {"xy.pcd: header", "x, y, z"});
  // A hostile header: a huge cloud claimed by a tiny file.
  expect_input_error(
      [&] {
        parse_point_cloud("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 60000\nHEIGHT 30000\nDATA binary\nxxxx", "pcd",
                          "big.pcd");
      },
      {"big.pcd: header", "exceeds"});
  // binary_compressed: a size header that lies, and corrupt LZF data.
  std::string comp = head + "DATA binary_compressed\n";
  std::string lie = comp;
  put<std::uint32_t>(lie, 5);
  put<std::uint32_t>(lie, 4000000000u);
  lie += "abcde";
  expect_input_error([&] { parse_point_cloud(lie, "pcd", "lie.pcd"); }, {"lie.pcd: byte ", "uncompressed size"});
  std::string corrupt = comp;
  put<std::uint32_t>(corrupt, 8);
  put<std::uint32_t>(corrupt, 48);
  corrupt += std::string("\xff\xff\xff\xff\xff\xff\xff\xff", 8);
  expect_input_error([&] { parse_point_cloud(corrupt, "pcd", "lzf.pcd"); }, {"lzf.pcd: byte ", "LZF"});
  fs::remove_all(dir);
}

TEST(PointCloudIo, RealKinectPcdFiles) {
  const fs::path pcl = shared_data() / "meshes" / "pcl_test" / "test";
  if (!fs::is_directory(pcl)) GTEST_SKIP() << "no shared data";
  // SOURCES.md: milk.pcd and milk_color.pcd hold the same 13,704 points (binary_compressed); the latter with rgba.
  const PointCloud milk = read_point_cloud(pcl / "milk.pcd");
  const PointCloud milk_color = read_point_cloud(pcl / "milk_color.pcd");
  EXPECT_EQ(milk.size(), 13704);
  EXPECT_FALSE(milk.has_colors());
  ASSERT_EQ(milk_color.size(), 13704);
  ASSERT_TRUE(milk_color.has_colors());
  EXPECT_EQ(milk.points(), milk_color.points());
  // A segmented object view a metre or so from the sensor: small extent, not all one colour.
  const Eigen::Vector3f extent = milk.points().colwise().maxCoeff() - milk.points().colwise().minCoeff();
  EXPECT_LT(extent.maxCoeff(), 0.5f);
  EXPECT_GT(extent.maxCoeff(), 0.05f);
  EXPECT_GT((milk_color.colors().cast<int>().rowwise() - milk_color.colors().row(0).cast<int>()).cwiseAbs().maxCoeff(),
            20);
  // The organised 640x480 Kinect scene: NaN points dropped.
  const PointCloud scene = read_point_cloud(pcl / "milk_cartoon_all_small_clorox.pcd");
  EXPECT_GT(scene.size(), 100000);
  EXPECT_LT(scene.size(), 640 * 480);
  EXPECT_TRUE(scene.points().allFinite());
  // GOOD descriptor captures (binary, x y z rgba): 4,054 / 4,158 / 4,947 points at 0.8-1.2 m.
  const fs::path good = shared_data() / "meshes" / "good_descriptor" / "point_cloud";
  const std::pair<const char*, int> counts[] = {{"bottle.pcd", 4054}, {"bowl.pcd", 4158}, {"plate.pcd", 4947}};
  for (const auto& [name, n] : counts) {
    const PointCloud c = read_point_cloud(good / name);
    EXPECT_EQ(c.size(), n) << name;
    EXPECT_TRUE(c.has_colors()) << name;
    const float range = c.points().rowwise().norm().mean();
    EXPECT_GT(range, 0.5f) << name;
    EXPECT_LT(range, 1.5f) << name;
  }
  // A PLY mesh read as a cloud keeps its vertices and normals.
  const PointCloud cam = read_point_cloud(good / "camera.ply");
  EXPECT_EQ(cam.size(), 45383);
  EXPECT_TRUE(cam.has_normals());
  EXPECT_TRUE(cam.has_colors());
  // Round trip of a real cloud through compressed PCD.
  const fs::path tmp = fresh_temp_dir("real_pcd");
  write_point_cloud(tmp / "milk.pcd", milk_color, false, true);
  expect_same(milk_color, read_point_cloud(tmp / "milk.pcd"));
  fs::remove_all(tmp);
}

// mrf3d eval garment on a tiny setting: a small cloth sheet, few grasp points, few frames, a coarse volume.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "test_data.h"

namespace mrf3d {
namespace {

// A 0.3 m square sheet of n × n vertices in the y = 0 plane (the garment files' y-up convention).
TriangleMesh sheet(int n) {
  Points3f v(n * n, 3);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) v.row(j * n + i) << 0.3f * i / (n - 1), 0, 0.3f * j / (n - 1);
  Triangles3i t(2 * (n - 1) * (n - 1), 3);
  int r = 0;
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n, d = c + 1;
      t.row(r++) << a, b, d;
      t.row(r++) << a, d, c;
    }
  return TriangleMesh(std::move(v), std::move(t));
}

TEST(EvalGarmentCli, TinyEndToEnd) {
  const auto dir = test::fresh_temp_dir("eval_garment_cli");
  const auto mesh = dir / "sheet.ply";
  write_triangle_mesh(mesh, sheet(9));
  const auto out = dir / "out";
  const std::vector<std::string> tiny = {
      "--limit-grasps", "5",    "--calibration-poses", "2",     "--test-poses", "3",
      "--frames",       "6",    "--voxels-per-metre",  "40",    "--materials",  "soft",
      "--settle-speed", "0.05", "--known-rotation",    "--json"};
  std::vector<std::string> args = {"eval", "garment",    "--mesh", mesh.string(), "--scale",
                                   "1",    "--category", "sheet",  "--out",       out.string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  // The CDF plot is drawn with cairo, whose fontconfig keeps caches that LeakSanitizer reports at exit: suppress
  // exactly that library for the child process (as tests/restore/test_deblur_cli.cpp does).
  std::ofstream(dir / "lsan.supp") << "leak:libfontconfig\n";
  const char* old_lsan = std::getenv("LSAN_OPTIONS");
  const std::string saved_lsan = old_lsan ? old_lsan : "";
  setenv("LSAN_OPTIONS", ("suppressions=" + (dir / "lsan.supp").string()).c_str(), 1);
  const auto r = test::run_cli(args);
  if (old_lsan)
    setenv("LSAN_OPTIONS", saved_lsan.c_str(), 1);
  else
    unsetenv("LSAN_OPTIONS");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["test_captures"], 3);
  EXPECT_EQ(j["calibration_captures"], 2);
  EXPECT_EQ(j["database_entries"], 5);
  for (const char* key : {"mean_error_plain_m", "median_error_plain_m", "mean_error_weighted_m",
                          "median_error_weighted_m", "mean_recognition_ms", "mean_reconstruction_s"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    const double v = j[key].get<double>();
    EXPECT_TRUE(std::isfinite(v) && v >= 0) << key << " = " << v;
  }
  // Errors are geodesic distances on a 0.3 m sheet: at most its diagonal.
  EXPECT_LE(j["mean_error_plain_m"].get<double>(), 0.43);
  EXPECT_TRUE(std::filesystem::is_regular_file(out / "error_cdf.png"));
  EXPECT_TRUE(std::filesystem::is_regular_file(out / "result.json"));
  std::ifstream csv(out / "captures.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 1 + 3);  // header + one row per test capture

  // Bad input: a mesh without faces exits 1 and writes nothing.
  const auto points = dir / "points.ply";
  {
    std::ofstream f(points);
    f << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";
  }
  const auto bad_out = dir / "bad";
  args = {"eval", "garment", "--mesh", points.string(), "--category", "sheet", "--out", bad_out.string()};
  args.insert(args.end(), tiny.begin(), tiny.end());
  const auto b = test::run_cli(args);
  EXPECT_EQ(b.exit_code, 1) << b.out;
  EXPECT_NE(b.err.find("points.ply"), std::string::npos) << b.err;
  EXPECT_FALSE(std::filesystem::exists(bad_out));
}

}  // namespace
}  // namespace mrf3d

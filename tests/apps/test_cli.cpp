// End-to-end tests of the mrf3d command line: exit codes, error messages, atomic outputs, determinism, and the
// scan's accuracy/completeness bounds.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_data.h"

namespace fs = std::filesystem;
using mrf3d::test::fresh_temp_dir;
using mrf3d::test::repo_root;
using mrf3d::test::run_cli;
using mrf3d::test::slurp;

namespace {
std::string milk() { return (repo_root() / "data/embedded/meshes/milk.ply").string(); }
}  // namespace

TEST(Cli, VersionAndUsageErrors) {
  auto r = run_cli({"--version"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("mrf3d "), std::string::npos);
  EXPECT_EQ(run_cli({}).exit_code, 2);
  EXPECT_EQ(run_cli({"no-such-command"}).exit_code, 2);
  EXPECT_EQ(run_cli({"scan", "--views", "3"}).exit_code, 2);  // --mesh and --out missing
  EXPECT_EQ(run_cli({"capture", milk(), "--out", "x", "--mode", "sideways"}).exit_code, 2);
  EXPECT_EQ(run_cli({"scan", "--help"}).exit_code, 0);
}

TEST(Cli, MissingInputIsARuntimeErrorNamingTheFile) {
  const fs::path dir = fresh_temp_dir("cli_missing");
  auto r = run_cli({"scan", "--mesh", "/nonexistent/mesh.obj", "--out", (dir / "scan.ply").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent/mesh.obj"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::is_empty(dir)) << "no output may be written on error";
}

TEST(Cli, DegenerateMeshIsRejected) {
  const fs::path dir = fresh_temp_dir("cli_degenerate");
  std::ofstream(dir / "flat.obj") << "v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n";
  std::ofstream(dir / "nan.obj") << "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n";
  for (const char* name : {"flat.obj", "nan.obj"}) {
    auto r = run_cli({"scan", "--mesh", (dir / name).string(), "--out", (dir / "scan.ply").string()});
    EXPECT_EQ(r.exit_code, 1) << name;
    EXPECT_NE(r.err.find(name), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "scan.ply"));
  }
}

TEST(Cli, ScanIsCloseButIncompleteAndDeterministic) {
  const fs::path dir = fresh_temp_dir("cli_scan");
  const std::string a = (dir / "a.ply").string(), b = (dir / "b.ply").string();
  ASSERT_EQ(run_cli({"scan", "--mesh", milk(), "--views", "2", "--size", "0.25", "--seed", "3", "--out", a}).exit_code,
            0);
  ASSERT_EQ(run_cli({"scan", "--mesh", milk(), "--views", "2", "--size", "0.25", "--seed", "3", "--out", b}).exit_code,
            0);
  EXPECT_EQ(slurp(a), slurp(b)) << "same seed, same scan";
  auto r = run_cli({"compare", milk(), a, "--json", "--samples", "50000"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // The source is 25 cm long (milk.ply is in metres and --size 0.25 keeps its scale). Stated bounds: what the scan
  // holds lies within 2 mm of the source on average (sensor noise at ~0.8 m is ~1.5 mm, voxel 1.6 mm); the symmetric
  // Chamfer distance, which also counts the parts no view saw, stays under 1 cm; two views cannot see it all.
  EXPECT_LT(j["mean_b_to_a"].get<double>(), 0.002) << r.out;
  EXPECT_LT(j["chamfer"].get<double>(), 0.010) << r.out;
  EXPECT_LT(j["coverage"].get<double>(), 0.95) << r.out;
  EXPECT_GT(j["coverage"].get<double>(), 0.2) << r.out;
}

TEST(Cli, CaptureWritesTheFolderLayoutAndFuseReadsIt) {
  const fs::path dir = fresh_temp_dir("cli_capture");
  const fs::path cap = dir / "cap";
  auto r = run_cli(
      {"capture", milk(), "--mode", "orbit", "--frames", "6", "--size", "0.25", "--out", cap.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"depth/000000.png", "depth/000005.png", "color/000005.png", "intrinsics.json", "trajectory.log",
                        "capture.json"})
    EXPECT_TRUE(fs::exists(cap / f)) << f;
  r = run_cli({"fuse", cap.string(), "--out", (dir / "fused.ply").string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(nlohmann::json::parse(r.out)["mesh"]["triangles"].get<int>(), 1000);
}

TEST(Cli, FuseRejectsBadFolders) {
  const fs::path dir = fresh_temp_dir("cli_fuse_bad");
  const fs::path cap = dir / "cap";
  ASSERT_EQ(run_cli({"capture", milk(), "--mode", "views", "--frames", "3", "--size", "0.25", "--no-color", "--out",
                     cap.string()})
                .exit_code,
            0);
  // A trajectory shorter than the frame list.
  std::ofstream(dir / "short.log") << "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  auto r =
      run_cli({"fuse", cap.string(), "--trajectory", (dir / "short.log").string(), "--out", (dir / "o.ply").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("short.log"), std::string::npos) << r.err;
  // Intrinsics that do not match the image size.
  std::ofstream(dir / "k.json")
      << R"({"width":320,"height":240,"intrinsic_matrix":[262.5,0,0,0,262.5,0,159.5,119.5,1]})";
  r = run_cli({"fuse", cap.string(), "--intrinsics", (dir / "k.json").string(), "--out", (dir / "o.ply").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("320x240"), std::string::npos) << r.err;
  // A folder without depth frames.
  fs::create_directories(dir / "empty/depth");
  r = run_cli({"fuse", (dir / "empty").string(), "--out", (dir / "o.ply").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("depth"), std::string::npos) << r.err;
  // Depth frames with no valid pixel inside the segmentation box.
  r = run_cli({"fuse", cap.string(), "--box", "5,5,5,6,6,6", "--out", (dir / "o.ply").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("valid"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "o.ply"));
}

TEST(Cli, CaptureIsTheSameForAnyThreadCount) {
  const fs::path dir = fresh_temp_dir("cli_threads");
  for (const char* threads : {"1", "2"})
    ASSERT_EQ(run_cli({"capture", milk(), "--mode", "views", "--frames", "2", "--size", "0.25", "--seed", "5",
                       "--threads", threads, "--out", (dir / threads).string()})
                  .exit_code,
              0);
  for (const char* f : {"depth/000000.png", "depth/000001.png", "color/000001.png", "trajectory.log"})
    EXPECT_EQ(slurp(dir / "1" / f), slurp(dir / "2" / f)) << f;
  auto r = run_cli({"capture", milk(), "--mode", "views", "--frames", "2", "--size", "0.25", "--seed", "6", "--out",
                    (dir / "other").string()});
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_NE(slurp(dir / "1" / "depth/000000.png"), slurp(dir / "other" / "depth/000000.png")) << "seed matters";
}

TEST(Cli, CompareReportsDistancesAndCoverage) {
  // A mesh against itself: distances near 0 and full coverage.
  auto r = run_cli({"compare", milk(), milk(), "--json", "--samples", "20000"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LT(j["chamfer"].get<double>(), 0.002);
  EXPECT_GT(j["coverage"].get<double>(), 0.99);
  // A malformed second file is named in the error.
  const fs::path dir = fresh_temp_dir("cli_compare");
  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n";
  r = run_cli({"compare", milk(), (dir / "bad.off").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.off"), std::string::npos) << r.err;
}

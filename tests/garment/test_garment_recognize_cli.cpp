#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "garment_shapes.h"
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "test_data.h"

namespace mrf3d {
namespace {

// A database whose entries are the synthetic shapes: entry i is "grasp point" i of a stand-in rest mesh.
std::filesystem::path synthetic_database(const std::filesystem::path& dir) {
  const std::vector<TriangleMesh> shapes = test::synthetic_garments();
  const TriangleMesh rest = shapes[0];
  std::vector<GraspPoint> grasps;
  for (int i = 0; i < static_cast<int>(shapes.size()); ++i)
    grasps.push_back({i * 10, rest.vertices().row(i * 10).transpose(), Eigen::Vector2f::Zero(), 0});
  GarmentDatabase db("synthetic", "shapes", rest, grasps);
  for (int i = 0; i < static_cast<int>(shapes.size()); ++i) {
    GarmentDatabaseEntry e{"synthetic",
                           "shapes",
                           i,
                           i * 10,
                           GarmentMaterial{"default", 1, 0.5f, 0.3f, 0.2f},
                           shapes[static_cast<std::size_t>(i)]};
    db.add(std::move(e));
  }
  db.save(dir / "db");
  return dir / "db";
}

TEST(GarmentCli, IndexCaptureRecognize) {
  const auto dir = test::fresh_temp_dir("garment_cli");
  const auto db = synthetic_database(dir);
  // A coarse rig; under the sanitizers 12 frames fused with the known rotation (ICP needs small steps).
  const bool sanitized = std::getenv("MRF3D_SANITIZED") != nullptr;
  const std::vector<std::string> rig = {"--frames", sanitized ? "12" : "36", "--voxels-per-metre",
                                        "128",      "--volume-dims",         "80,104,80"};
  auto with_rig = [&](std::vector<std::string> args) {
    args.insert(args.end(), rig.begin(), rig.end());
    if (sanitized && args[1] != "capture") args.push_back("--known-rotation");
    return args;
  };
  const auto index = dir / "db.idx";
  auto r = test::run_cli({"garment", "index", "--db", db.string(), "--out", index.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(HammingIndex::load(index).ntotal(), 5);

  const auto capture = dir / "capture";
  r = test::run_cli(
      with_rig({"garment", "capture", "--db", db.string(), "--entry", "3", "--no-noise", "--out", capture.string()}));
  ASSERT_EQ(r.exit_code, 0) << r.err;

  const auto marked = dir / "marked.ply";
  r = test::run_cli(with_rig({"garment", "recognize", "--db", db.string(), "--index", index.string(), capture.string(),
                              "--marked", marked.string(), "--json"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["entry"], 3);
  EXPECT_EQ(j["grasp_vertex"], 30);
  EXPECT_EQ(j["correct"], true);
  EXPECT_EQ(j["grasp_position_m"].size(), 3u);
  const TriangleMesh m = read_triangle_mesh(marked);
  ASSERT_TRUE(m.has_vertex_colors());
  EXPECT_EQ(m.vertex_colors()(30, 0), 230);  // predicted: red

  // Bad input: a folder without frames, a corrupted index — exit 1, a message naming the input.
  std::filesystem::create_directories(dir / "empty");
  r = test::run_cli(with_rig({"garment", "recognize", "--db", db.string(), (dir / "empty").string()}));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("empty"), std::string::npos) << r.err;
  {
    std::fstream f(index, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    f.put('\x5a');
  }
  r = test::run_cli(
      with_rig({"garment", "recognize", "--db", db.string(), "--index", index.string(), capture.string()}));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("db.idx"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace mrf3d

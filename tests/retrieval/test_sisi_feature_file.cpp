// The --feature-cache file: every SisiFeatures field round-trips bit for bit; a damaged file is an InputError
// naming it, never features.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/retrieval/compute_sisi_features.h"
#include "mrf3d/retrieval/sisi_feature_file.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d {
namespace {

SisiFeatures milk_features() {
  const TriangleMesh mesh = read_triangle_mesh(test::repo_root() / "data/embedded/meshes/milk.ply");
  SisiOptions o;
  o.dense_points = 50;
  Rng rng(3);
  return compute_sisi_features(mesh, o, rng, "milk");
}

TEST(SisiFeatureFile, RoundTripsEveryField) {
  const SisiFeatures f = milk_features();
  ASSERT_GT(f.positions.rows(), 0);
  ASSERT_GT(f.dense_descriptors.rows(), 0);
  const auto dir = test::fresh_temp_dir("sisi_feature_file");
  write_sisi_features(dir / "f.sisi", f);
  const SisiFeatures g = read_sisi_features(dir / "f.sisi");
  EXPECT_EQ(g.positions, f.positions);
  EXPECT_EQ(g.normals, f.normals);
  EXPECT_EQ(g.scales, f.scales);
  EXPECT_EQ(g.responses, f.responses);
  EXPECT_EQ(g.levels, f.levels);
  EXPECT_EQ(g.descriptors, f.descriptors);
  EXPECT_EQ(g.spacing, f.spacing);
  EXPECT_EQ(g.samples, f.samples);
  EXPECT_EQ(g.dense_positions, f.dense_positions);
  EXPECT_EQ(g.dense_scales, f.dense_scales);
  EXPECT_EQ(g.dense_descriptors, f.dense_descriptors);
  std::filesystem::remove_all(dir);
}

TEST(SisiFeatureFile, DamagedFilesAreErrorsNamingTheFile) {
  const auto dir = test::fresh_temp_dir("sisi_feature_file_bad");
  write_sisi_features(dir / "f.sisi", milk_features());
  const std::string bytes = test::slurp(dir / "f.sisi");
  auto expect_error = [&](const std::string& content, const char* what) {
    const auto p = dir / "bad.sisi";
    std::ofstream(p, std::ios::binary) << content;
    try {
      read_sisi_features(p);
      ADD_FAILURE() << what << ": no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.sisi"), std::string::npos) << what << ": " << e.what();
    }
  };
  expect_error(bytes.substr(0, bytes.size() / 2), "truncated");
  std::string flipped = bytes;
  flipped[bytes.size() - 7] = static_cast<char>(flipped[bytes.size() - 7] ^ 0x10);
  expect_error(flipped, "one bit flipped");
  expect_error("not a feature file", "other content");
  EXPECT_THROW(read_sisi_features(dir / "missing.sisi"), InputError);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mrf3d

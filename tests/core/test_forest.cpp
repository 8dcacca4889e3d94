#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <cstring>

#include "mrf3d/core/forest.h"
#include "mrf3d/util/error.h"
#include "synthetic.h"
#include "test_data.h"

using namespace mrf3d;
using namespace mrf3d::test;
namespace fs = std::filesystem;

namespace {
struct Problem {
  Dataset train, test;  // same five classes
};

// Five well-separated Gaussian classes in 64-d (means ~ N(0, 0.5² I): pairwise distance ≈ 5.7σ).
Problem five_classes(Rng& rng, int n_train, int n_test) {
  const RowMatrixXf means = RowMatrixXf::NullaryExpr(5, 64, [&] { return gaussian_vector(1, rng)[0]; }) * 0.5f;
  return {gaussian_classes(means, n_train, rng), gaussian_classes(means, n_test, rng)};
}

ForestOptions small_forest() {
  ForestOptions o;
  o.num_trees = sanitized() ? 8 : 24;
  o.tree.max_depth = 8;
  o.tree.optimize_threshold = true;
  return o;
}
}  // namespace

TEST(Forest, ClassifiesGaussianClasses) {
  Rng rng(21);
  const Problem p = five_classes(rng, 200, 200);
  RandomObliqueSplitProposer proposer(
      {.num_directions = 16, .thresholds_per_direction = 1, .mean_difference_directions = 4});
  Forest forest;
  forest.train(p.train.x, p.train.labels, 5, proposer, small_forest(), rng);
  EXPECT_EQ(forest.num_trees(), small_forest().num_trees);
  EXPECT_EQ(forest.dim(), 64);
  EXPECT_EQ(forest.num_classes(), 5);

  std::vector<std::int32_t> top1(p.test.labels.size());
  forest.predict_top1(p.test.x, top1);
  const double acc = accuracy(p.test.labels, top1);
  std::printf("forest of %d trees: held-out accuracy %.4f\n", forest.num_trees(), acc);
  EXPECT_GT(acc, 0.95);
  // The forest beats its first tree alone.
  std::vector<std::int32_t> single(p.test.labels.size());
  forest.tree(0).predict_top1(p.test.x, single);
  EXPECT_GT(acc, accuracy(p.test.labels, single));

  // search: scores sorted, top-1 agrees with predict_top1 and with the dense mean's argmax.
  RowMatrixXf scores, proba;
  RowMatrixXi32 classes;
  forest.search(p.test.x, 7, scores, classes);
  forest.predict_proba(p.test.x, proba);
  ASSERT_EQ(scores.rows(), p.test.x.rows());
  ASSERT_EQ(classes.cols(), 7);
  for (Eigen::Index i = 0; i < scores.rows(); ++i) {
    EXPECT_EQ(classes(i, 0), top1[static_cast<std::size_t>(i)]);
    EXPECT_NEAR(proba.row(i).sum(), 1.0f, 1e-4f);
    Eigen::Index arg;
    proba.row(i).maxCoeff(&arg);
    EXPECT_FLOAT_EQ(proba(i, arg), scores(i, 0));
    for (int j = 1; j < 7; ++j) {
      EXPECT_LE(scores(i, j), scores(i, j - 1));
      if (j >= 5) {  // only 5 classes exist
        EXPECT_EQ(classes(i, j), -1);
        EXPECT_EQ(scores(i, j), 0.0f);
      } else if (classes(i, j) >= 0) {
        EXPECT_FLOAT_EQ(scores(i, j), proba(i, classes(i, j)));
      }
    }
  }
}

TEST(Forest, SubsamplingWithoutReplacement) {
  Rng rng(22);
  const Problem p = five_classes(rng, 100, 100);
  RandomObliqueSplitProposer proposer(
      {.num_directions = 16, .thresholds_per_direction = 4, .mean_difference_directions = 2});
  ForestOptions o = small_forest();
  o.num_trees = 16;
  o.bootstrap = false;
  o.sample_fraction = 0.5f;
  o.tree.optimize_threshold = false;
  Forest forest;
  forest.train(p.train.x, p.train.labels, 5, proposer, o, rng);
  int total = 0;
  for (std::int32_t s : forest.tree(0).leaf_sizes()) total += s;
  EXPECT_EQ(total, 250);
  std::vector<std::int32_t> top1(p.test.labels.size());
  forest.predict_top1(p.test.x, top1);
  EXPECT_GT(accuracy(p.test.labels, top1), 0.9);
  o.sample_fraction = 1.5f;
  EXPECT_THROW(forest.train(p.train.x, p.train.labels, 5, proposer, o, rng), Error);
}

TEST(Forest, DeterministicAndRoundTrips) {
  Rng data_rng(23);
  const Problem p = five_classes(data_rng, 100, 50);
  RandomObliqueSplitProposer proposer({.num_directions = 8, .thresholds_per_direction = 2});
  const fs::path dir = fresh_temp_dir("forest_roundtrip");
  auto train_to = [&](const fs::path& path, int threads, std::uint64_t seed) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    Rng rng(seed);
    Forest f;
    f.train(p.train.x, p.train.labels, 5, proposer, small_forest(), rng);
    f.save(path);
    return f;
  };
  const Forest a = train_to(dir / "a.bin", 1, 9);
  train_to(dir / "b.bin", 3, 9);
  train_to(dir / "c.bin", 2, 10);
  EXPECT_EQ(file_bytes(dir / "a.bin"), file_bytes(dir / "b.bin"));
  EXPECT_NE(file_bytes(dir / "a.bin"), file_bytes(dir / "c.bin"));

  const Forest back = Forest::load(dir / "a.bin");
  EXPECT_EQ(back.num_trees(), a.num_trees());
  RowMatrixXf sa, sb;
  RowMatrixXi32 ca, cb;
  a.search(p.test.x, 3, sa, ca);
  back.search(p.test.x, 3, sb, cb);
  EXPECT_EQ(ca, cb);
  EXPECT_EQ(sa, sb);
  back.save(dir / "again.bin");
  EXPECT_EQ(file_bytes(dir / "a.bin"), file_bytes(dir / "again.bin"));

  Forest r = back;
  r.reset();
  EXPECT_TRUE(r.empty());
  EXPECT_THROW(r.search(p.test.x, 1, sa, ca), Error);
  EXPECT_THROW(r.save(dir / "empty.bin"), Error);
  fs::remove_all(dir);
}

TEST(Forest, RejectsMalformedFilesAndQueries) {
  Rng rng(24);
  const Problem p = five_classes(rng, 40, 10);
  RandomObliqueSplitProposer proposer({.num_directions = 4, .thresholds_per_direction = 2});
  ForestOptions o = small_forest();
  o.num_trees = 3;
  Forest forest;
  forest.train(p.train.x, p.train.labels, 5, proposer, o, rng);
  RowMatrixXf s;
  RowMatrixXi32 c;
  EXPECT_THROW(forest.search(RowMatrixXf::Zero(2, 63), 1, s, c), InputError);
  EXPECT_THROW(forest.search(p.test.x, 0, s, c), Error);

  const fs::path dir = fresh_temp_dir("forest_malformed");
  const fs::path good = dir / "f.bin", bad = dir / "bad.bin";
  forest.save(good);
  const std::vector<std::uint8_t> bytes = file_bytes(good);
  auto expect_error = [&](const std::vector<std::uint8_t>& b, const std::string& needle) {
    write_bytes(bad, b);
    try {
      Forest::load(bad);
      FAIL() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), bad.string());
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error(std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + 30), "truncated");
  std::vector<std::uint8_t> b = bytes;
  b[bytes.size() - 100] ^= 0x40;
  expect_error(b, "checksum");
  b = bytes;
  b[8 + 4 + std::strlen("mrf3d.forest")] = 7;
  expect_error(b, "version 7");
  expect_error(encode_binary_container("mrf3d.linear_split_tree", 1, {}), "format");
  // A checksummed payload claiming one more tree than it holds.
  BinaryReader r = read_binary_file(good, "mrf3d.forest", 2);
  std::vector<std::uint8_t> payload(r.remaining());
  r.read_bytes(payload.data(), payload.size());
  payload[8] = 4;  // num_trees 3 → 4
  expect_error(encode_binary_container("mrf3d.forest", 2, payload), "truncated");
  fs::remove_all(dir);
}

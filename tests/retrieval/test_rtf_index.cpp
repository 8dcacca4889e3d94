// RtfIndex on synthetic part-based models: a query from a database model ranks it first; the pairwise term
// prefers the spatially consistent model over a part-scrambled twin; save / load round trips; bad files rejected.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "synthetic_models.h"
#include "test_data.h"

namespace mrf3d {
namespace {

RtfIndexOptions small_options() {
  RtfIndexOptions o;
  o.unary_trees = test::sanitized() ? 8 : 24;
  o.unary_depth = 10;
  o.voxel_trees = 4;
  o.voxel_depth = 6;
  o.split.nonzeros = 4;
  o.max_eval_samples = 512;
  return o;
}

struct Fixture {
  std::vector<test::SyntheticModel> models;
  RtfIndex index;
};

// N models of `parts` parts; model 1 is model 0 with its parts' positions permuted (same descriptors).
Fixture make_fixture(int N, int parts, int dim) {
  Fixture f;
  Rng rng(11);
  for (int n = 0; n < N; ++n) f.models.push_back(test::random_model(parts, dim, rng));
  f.models[1].prototypes = f.models[0].prototypes;
  for (int p = 0; p < parts; ++p) f.models[1].centres.row(p) = f.models[0].centres.row((p * 7 + 3) % parts);
  for (int n = 0; n < N; ++n) {
    const auto feats = test::sample_features(f.models[static_cast<std::size_t>(n)], 12, 0.5f, rng);
    f.index.add_model("model" + std::to_string(n), n < 2 ? "twins" : "cat" + std::to_string(n), feats.descriptors,
                      feats.positions);
  }
  Rng build_rng(5);
  f.index.build(small_options(), build_rng);
  return f;
}

TEST(RtfIndex, QueryFromAModelRanksItFirst) {
  Fixture f = make_fixture(8, 16, 16);
  Rng rng(99);
  for (int n = 2; n < 8; ++n) {
    const auto q = test::sample_features(f.models[static_cast<std::size_t>(n)], 3, 0.5f, rng);
    for (double lambda : {1.0, 0.9}) {
      RtfSearchStats st;
      const auto hits = f.index.search(q.descriptors, q.positions, 3, lambda, &st);
      ASSERT_EQ(hits.size(), 3u);
      EXPECT_EQ(hits[0].model, n) << "lambda " << lambda;
      EXPECT_GE(hits[0].score, hits[1].score);
      if (lambda < 1) {
        EXPECT_GT(st.edges, 0);
      }
    }
  }
}

// The unary floor ε: every score becomes log(1 + μ/ε) of the plain (ε = 0) score, zeros stay zeros, the unary
// ranking is the plain sum of those; a negative ε is refused.
TEST(RtfIndex, UnaryFloorPoolsLogScores) {
  Fixture f = make_fixture(6, 12, 16);
  Rng rng(7);
  const auto q = test::sample_features(f.models[3], 4, 0.5f, rng);
  const double eps = f.index.options().unary_floor;
  ASSERT_GT(eps, 0.0);
  RowMatrixXf pooled, plain;
  f.index.unary_scores(q.descriptors, pooled);
  f.index.set_unary_floor(0.0);
  f.index.unary_scores(q.descriptors, plain);
  ASSERT_EQ(pooled.rows(), plain.rows());
  int zeros = 0;
  for (Eigen::Index i = 0; i < plain.rows(); ++i)
    for (Eigen::Index n = 0; n < plain.cols(); ++n) {
      EXPECT_FLOAT_EQ(pooled(i, n), std::log1p(plain(i, n) / static_cast<float>(eps)));
      zeros += plain(i, n) == 0.0f;
    }
  EXPECT_GT(zeros, 0);
  f.index.set_unary_floor(eps);
  const auto hits = f.index.search(q.descriptors, q.positions, 6, 1.0);
  EXPECT_EQ(hits[0].model, 3);
  EXPECT_NEAR(hits[0].score, pooled.col(3).cast<double>().sum(), 1e-3 * hits[0].score);
  EXPECT_THROW(f.index.set_unary_floor(-1e-3), Error);
  EXPECT_EQ(f.index.options().unary_floor, eps);
}

TEST(RtfIndex, PairwisePrefersTheSpatiallyConsistentModel) {
  // Model 1 has model 0's descriptors at permuted places: the unary cannot tell them apart; a query from model 0
  // (neighbouring keypoints from neighbouring parts) must rank model 0 above model 1 with the pairwise term.
  // Every form: distance agreement (the default), and the seed's spread against both chance levels.
  Fixture f = make_fixture(6, 16, 16);
  ASSERT_EQ(f.index.pairwise_term(), PairwiseTerm::distance_agreement);
  struct Form {
    PairwiseTerm term;
    PairwiseChance chance;
    const char* what;
  };
  for (const Form form : {Form{PairwiseTerm::distance_agreement, PairwiseChance::query, "distance agreement"},
                          Form{PairwiseTerm::spread, PairwiseChance::model, "spread, model chance"},
                          Form{PairwiseTerm::spread, PairwiseChance::query, "spread, query chance"}}) {
    f.index.set_pairwise_term(form.term);
    f.index.set_pairwise_chance(form.chance);
    Rng rng(3);
    int wins = 0;
    const int trials = 6;
    for (int t = 0; t < trials; ++t) {
      const auto q = test::sample_features(f.models[0], 4, 0.5f, rng);
      auto score_of = [&](const std::vector<RetrievalHit>& hits, int model) {
        for (const auto& h : hits)
          if (h.model == model) return h.score;
        return -1.0;
      };
      const auto rtf = f.index.search(q.descriptors, q.positions, 6, 0.9);
      const auto unary = f.index.search(q.descriptors, q.positions, 6, 1.0);
      wins += score_of(rtf, 0) > score_of(rtf, 1);
      // Relative margin of the pairwise ranking exceeds the unary one.
      EXPECT_GT(score_of(rtf, 0) / score_of(rtf, 1), score_of(unary, 0) / score_of(unary, 1)) << form.what;
    }
    EXPECT_EQ(wins, trials) << form.what;
  }
  f.index.set_pairwise_term(PairwiseTerm::distance_agreement);
  EXPECT_THROW(f.index.set_agreement_weight(-1.0), Error);
  EXPECT_THROW(f.index.set_rerank_candidates(-1), Error);
  // κ = 0: the agreement term adds nothing, the scores are the unary's.
  f.index.set_agreement_weight(0.0);
  Rng rng(4);
  const auto q = test::sample_features(f.models[2], 4, 0.5f, rng);
  const auto flat = f.index.search(q.descriptors, q.positions, 6, 0.9),
             unary = f.index.search(q.descriptors, q.positions, 6, 1.0);
  for (std::size_t i = 0; i < flat.size(); ++i) {
    EXPECT_EQ(flat[i].model, unary[i].model);
    EXPECT_NEAR(flat[i].score, unary[i].score, 1e-6 * std::abs(unary[i].score));
  }
}

TEST(RtfIndex, SaveLoadRoundTripAndBadFiles) {
  Fixture f = make_fixture(4, 8, 16);
  const auto dir = test::fresh_temp_dir("rtf_index");
  const auto path = dir / "db.mrf3d-index";
  f.index.save(path);
  const RtfIndex loaded = RtfIndex::load(path);
  EXPECT_EQ(loaded.num_models(), 4);
  EXPECT_EQ(loaded.model_category(1), "twins");
  Rng rng(1);
  const auto q = test::sample_features(f.models[2], 3, 0.5f, rng);
  const auto a = f.index.search(q.descriptors, q.positions, 4), b = loaded.search(q.descriptors, q.positions, 4);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].model, b[i].model);
    EXPECT_DOUBLE_EQ(a[i].score, b[i].score);
  }
  // Truncated, corrupted, other version: InputError naming the file.
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto write = [&](const std::filesystem::path& p, const std::vector<char>& b) {
    std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
  };
  auto truncated = bytes;
  truncated.resize(bytes.size() / 2);
  write(dir / "truncated", truncated);
  auto corrupted = bytes;
  corrupted[corrupted.size() - 10] ^= 0x5a;
  write(dir / "corrupted", corrupted);
  auto version = bytes;
  // Header: magic (8), name length (4), name (15 bytes "mrf3d.rtf_index"), then the u32 version.
  version[8 + 4 + 15] = 9;
  write(dir / "version", version);
  for (const char* name : {"truncated", "corrupted", "version"}) {
    try {
      (void)RtfIndex::load(dir / name);
      ADD_FAILURE() << name << " loaded";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW((void)RtfIndex::load(dir / "missing"), InputError);
}

// An index written by the stop-13 binary (version 2: dense split rows, one zlib stream; tests/retrieval/data/
// README.md says how it was made) still loads, and saved again (version 3: compact rows, a zstd frame per tree) it
// ranks every query the same, with the same scores. A damaged frame inside a valid container names its tree.
TEST(RtfIndex, ReadsVersion2FilesAndRewritesThemAsVersion3) {
  const auto old_file = test::repo_root() / "tests/retrieval/data/rtf_index_v2.idx";
  const RtfIndex v2 = RtfIndex::load(old_file);
  ASSERT_EQ(v2.num_models(), 8);
  EXPECT_EQ(v2.model_category(0), "box");
  const auto dir = test::fresh_temp_dir("rtf_index_v2");
  v2.save(dir / "v3.idx");
  const RtfIndex v3 = RtfIndex::load(dir / "v3.idx");
  Rng rng(5);
  for (int q = 0; q < 6; ++q) {
    const Eigen::Index n = 20 + 15 * q;
    RowMatrixXf d = (RowMatrixXf::Random(n, v2.dim()).array() + 1.0f) * 0.5f;
    const Points3f p = Points3f::Random(n, 3);
    for (const double lambda : {1.0, 0.9}) {
      const auto a = v2.search(d, p, 8, lambda), b = v3.search(d, p, 8, lambda);
      ASSERT_EQ(a.size(), b.size());
      for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].model, b[i].model) << "query " << q << " rank " << i;
        EXPECT_EQ(a[i].score, b[i].score) << "query " << q << " rank " << i;
      }
    }
  }
  // One byte of the last tree's frame changed, the container's checksum made right again.
  BinaryReader r = read_binary_file(dir / "v3.idx", "mrf3d.rtf_index", 3);
  std::vector<std::uint8_t> payload(r.remaining());
  r.read_bytes(payload.data(), payload.size());
  payload[payload.size() - 20] ^= 0x5a;
  const auto bytes = encode_binary_container("mrf3d.rtf_index", 3, payload);
  std::ofstream(dir / "frame.idx", std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  try {
    (void)RtfIndex::load(dir / "frame.idx");
    ADD_FAILURE() << "a damaged tree frame loaded";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("voxel forest 7 tree"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(RtfIndex, RejectsBadInput) {
  RtfIndex idx;
  RowMatrixXf none(0, 16);
  EXPECT_THROW(idx.add_model("empty", "c", none, Points3f(0, 3)), InputError);
  RowMatrixXf one = RowMatrixXf::Ones(2, 16);
  EXPECT_THROW(idx.add_model("rows", "c", one, Points3f::Zero(3, 3)), InputError);
  idx.add_model("a", "c", one, Points3f::Zero(2, 3));
  Rng rng(1);
  EXPECT_THROW(idx.build(small_options(), rng), Error);           // one model only
  EXPECT_THROW(idx.search(one, Points3f::Zero(2, 3), 1), Error);  // not built
  Fixture f = make_fixture(4, 8, 16);
  EXPECT_THROW(f.index.search(none, Points3f(0, 3), 1), InputError);
  EXPECT_THROW(f.index.search(RowMatrixXf::Ones(2, 8), Points3f::Zero(2, 3), 1), InputError);
}

}  // namespace
}  // namespace mrf3d

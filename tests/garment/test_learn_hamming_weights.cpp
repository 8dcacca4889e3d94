#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/learn_hamming_weights.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "random_pose_database.h"

namespace mrf3d {
namespace {

// Database: 30 poses with random codes. Calibration queries: a pose's code turned by a random shift, with the
// bottom 4 layers replaced by noise (the "material-dependent" part) and 2 % of the other bits flipped. The learned
// weights must trust the top layers more than the noisy bottom ones, and must not rank worse than no weights.
TEST(LearnHammingWeights, DownweightsUnreliableLayers) {
  const GarmentCodeLayout l;
  const test::NoisyPoseSet set = test::noisy_pose_set(l, 9, 30, 40, 12, 15, 0.02);
  const HammingIndex& db = set.db;
  const std::vector<std::int64_t>& db_labels = set.labels;
  const std::vector<std::uint64_t>& queries = set.queries;
  const std::vector<std::int64_t>& query_labels = set.query_labels;
  LearnWeightsOptions o;
  o.max_negatives = 10;
  o.c_grid.clear();  // the seed's C = 10 (plain Hamming already ranks these queries first: every C would tie)
  const LearnedWeights w = learn_hamming_weights(db, db_labels, queries, query_labels, o);
  ASSERT_EQ(w.weights.size(), static_cast<std::size_t>(l.words()) * 64);
  EXPECT_GT(w.pairs, 0);
  EXPECT_FALSE(w.fallback);
  double top = 0, bottom = 0;
  for (int s = 0; s < l.sectors; ++s)
    for (int ring = 0; ring < l.rings; ++ring) {
      for (int layer = 0; layer < 4; ++layer) top += w.weights[l.weight_index(layer, ring, s)];
      for (int layer = 12; layer < 16; ++layer) bottom += w.weights[l.weight_index(layer, ring, s)];
      // Tied sectors: every sector has the same weight.
      EXPECT_EQ(w.weights[l.weight_index(3, ring, s)], w.weights[l.weight_index(3, ring, 0)]);
    }
  EXPECT_GT(top, 2 * bottom) << "top " << top << " bottom " << bottom;
  for (const float v : w.weights) EXPECT_GE(v, 0.0f);
  EXPECT_GE(w.top1_weighted, w.top1_plain);

  // A query whose pose is not in the database is an error.
  std::vector<std::int64_t> bad = query_labels;
  bad[0] = 999;
  EXPECT_THROW(learn_hamming_weights(db, db_labels, queries, bad, o), Error);
}

// With few calibration queries, the towards-uniform regulariser at a small C stays close to unit weights (the plain
// distance), while the seed's ‖w‖² at the same C moves far from it; cross-validation reports its ranks.
TEST(LearnHammingWeights, TowardsUniformKeepsUnitWeightsAtSmallC) {
  const GarmentCodeLayout l;
  Rng rng(10);
  std::bernoulli_distribution half(0.5), rare(0.05);
  HammingIndex db(l);
  std::vector<std::int64_t> db_labels;
  const std::vector<GarmentCode> codes = test::random_pose_database(l, 12, rng, db, db_labels);
  std::vector<std::uint64_t> queries;
  std::vector<std::int64_t> labels;
  for (int j = 0; j < 4; ++j) {
    GarmentCode c = codes[static_cast<std::size_t>(3 * j)];
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring)
          if (rare(rng)) c[l.word(layer, ring, s)] ^= std::uint64_t{1} << l.bit(layer, ring);
    queries.insert(queries.end(), c.begin(), c.end());
    labels.push_back(3 * j);
  }
  auto spread = [&](const LearnedWeights& w) {  // largest |w − 1| over the meaningful bits
    double m = 0;
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring)
          m = std::max(m, std::abs(static_cast<double>(w.weights[l.weight_index(layer, ring, s)]) - 1.0));
    return m;
  };
  LearnWeightsOptions o;
  o.c_grid.clear();
  o.toward_uniform = true;
  o.C = 1e-4;
  const LearnedWeights uniform = learn_hamming_weights(db, db_labels, queries, labels, o);
  EXPECT_LT(spread(uniform), 0.05);
  EXPECT_EQ(uniform.clipped, 0);
  o.toward_uniform = false;
  const LearnedWeights plain = learn_hamming_weights(db, db_labels, queries, labels, o);
  EXPECT_GT(spread(plain), 0.2);

  // Cross-validated C: one rank per grid entry, the chosen C is on the grid, ranks are at least 1.
  const LearnedWeights cv = learn_hamming_weights(db, db_labels, queries, labels);
  const LearnWeightsOptions defaults;
  ASSERT_EQ(cv.cv_rank_per_c.size(), defaults.c_grid.size());
  EXPECT_NE(std::find(defaults.c_grid.begin(), defaults.c_grid.end(), cv.C), defaults.c_grid.end());
  EXPECT_GE(cv.cv_rank_plain, 1.0);
  EXPECT_GE(cv.cv_rank_weighted, 1.0);
  EXPECT_EQ(cv.cv_rank_weighted, *std::min_element(cv.cv_rank_per_c.begin(), cv.cv_rank_per_c.end()));
}

// Database queries: each pose is stored twice ("materials" that differ in the bottom 4 layers), and only 2
// calibration captures exist. With database_queries the entries of each pose teach that the bottom layers change
// with the material: the top layers must outweigh them. A database with one entry per pose gives its queries no
// positive (an entry is not its own match), so they add no pair.
TEST(LearnHammingWeights, DatabaseQueriesLearnTheMaterialGapFromTheDatabase) {
  const GarmentCodeLayout l;
  Rng rng(21);
  HammingIndex poses(l);
  std::vector<std::int64_t> pose_labels;
  const std::vector<GarmentCode> base = test::random_pose_database(l, 20, rng, poses, pose_labels);
  std::vector<std::uint64_t> entries, queries;
  std::vector<std::int64_t> labels, query_labels;
  test::noisy_pose_queries(base, l, 40, 12, 15, 0.0, rng, entries, labels);
  test::noisy_pose_queries(base, l, 2, 12, 15, 0.01, rng, queries, query_labels);
  HammingIndex db(l);
  db.add(entries, labels);
  LearnWeightsOptions o;
  o.c_grid.clear();
  o.database_queries = true;
  const LearnedWeights w = learn_hamming_weights(db, labels, queries, query_labels, o);
  o.database_queries = false;
  const LearnedWeights calibration_only = learn_hamming_weights(db, labels, queries, query_labels, o);
  EXPECT_GT(w.pairs, calibration_only.pairs);
  double top = 0, bottom = 0;
  for (int ring = 0; ring < l.rings; ++ring) {
    for (int layer = 0; layer < 4; ++layer) top += w.weights[l.weight_index(layer, ring, 0)];
    for (int layer = 12; layer < 16; ++layer) bottom += w.weights[l.weight_index(layer, ring, 0)];
  }
  EXPECT_GT(top, 2 * bottom) << "top " << top << " bottom " << bottom;

  o.database_queries = true;
  const LearnedWeights single = learn_hamming_weights(poses, pose_labels, queries, query_labels, o);
  o.database_queries = false;
  EXPECT_EQ(single.pairs, learn_hamming_weights(poses, pose_labels, queries, query_labels, o).pairs);
}

// Queries whose bottom half of layers mimics the next pose (a systematic, pose-confusing gap): the plain distance
// prefers the wrong pose; with poses on a line (pose distance 1 cm per index step), the cross-validation over
// tyings scored by the held-out queries' pose distance, and graded pairs, must pick a tying that can weight
// layers, trust the top layers, and beat the plain distance on fresh queries it was not trained on.
TEST(LearnHammingWeights, GeodesicCriterionChoosesTyingAndBeatsPlain) {
  const GarmentCodeLayout l;
  Rng rng(11);
  std::bernoulli_distribution rare(0.02);
  std::uniform_int_distribution<int> any_shift(0, l.sectors - 1);
  const int poses = 30;
  HammingIndex db(l);
  std::vector<std::int64_t> db_labels;
  const std::vector<GarmentCode> codes = test::random_pose_database(l, poses, rng, db, db_labels);
  auto make_queries = [&](int count, int first, std::vector<std::uint64_t>& q, std::vector<std::int64_t>& labels,
                          std::vector<float>& dist) {
    for (int j = 0; j < count; ++j) {
      const int p = (first + 7 * j) % (poses - 1);
      GarmentCode c = codes[static_cast<std::size_t>(p)];
      const GarmentCode& next = codes[static_cast<std::size_t>(p + 1)];
      for (int s = 0; s < l.sectors; ++s)
        for (int layer = 0; layer < l.layers; ++layer)
          for (int ring = 0; ring < l.rings; ++ring) {
            const std::uint64_t m = std::uint64_t{1} << l.bit(layer, ring);
            std::uint64_t& w = c[l.word(layer, ring, s)];
            if (layer >= 8)
              w = (w & ~m) | (next[l.word(layer, ring, s)] & m);
            else if (rare(rng))
              w ^= m;
          }
      c = rotate_sectors(c, l, any_shift(rng));
      q.insert(q.end(), c.begin(), c.end());
      labels.push_back(p);
      for (int e = 0; e < poses; ++e) dist.push_back(0.01f * static_cast<float>(std::abs(e - p)));
    }
  };
  std::vector<std::uint64_t> queries, test_queries;
  std::vector<std::int64_t> labels, test_labels;
  std::vector<float> dist, test_dist;
  make_queries(8, 0, queries, labels, dist);
  make_queries(20, 3, test_queries, test_labels, test_dist);
  LearnWeightsOptions o;
  o.tying_grid = {WeightTying::ring, WeightTying::layer_ring, WeightTying::layer};
  o.criterion = CvCriterion::geodesic;
  o.relevant_radius = 0.005;
  o.graded_margin = 0.015;
  const LearnedWeights w = learn_hamming_weights(db, db_labels, queries, labels, o, dist);
  ASSERT_EQ(w.cv_settings.size(), o.tying_grid.size() * o.c_grid.size());
  EXPECT_GT(w.cv_error_plain, 0.005);  // the plain distance picks the next pose
  EXPECT_LT(w.cv_error_weighted, w.cv_error_plain);
  EXPECT_FALSE(w.kept_unit);
  EXPECT_NE(w.tying, WeightTying::ring);  // rings cannot tell the layers apart
  double top = 0, bottom = 0;
  for (int s = 0; s < l.sectors; ++s)
    for (int ring = 0; ring < l.rings; ++ring) {
      for (int layer = 0; layer < 8; ++layer) top += w.weights[l.weight_index(layer, ring, s)];
      for (int layer = 8; layer < 16; ++layer) bottom += w.weights[l.weight_index(layer, ring, s)];
    }
  EXPECT_GT(top, 1.5 * bottom) << "top " << top << " bottom " << bottom;
  // Fresh queries: the weighted distance finds their pose more often than the plain one.
  HammingIndex weighted = db;
  weighted.set_weights(w.weights);
  int plain_hits = 0, weighted_hits = 0;
  for (std::size_t j = 0; j < test_labels.size(); ++j) {
    const std::span<const std::uint64_t> q(test_queries.data() + j * static_cast<std::size_t>(l.words()),
                                           static_cast<std::size_t>(l.words()));
    float d = 0;
    std::int64_t id = -1;
    weighted.search(q, 1, std::span(&d, 1), std::span(&id, 1), HammingMetric::plain);
    plain_hits += id == test_labels[j];
    weighted.search(q, 1, std::span(&d, 1), std::span(&id, 1), HammingMetric::weighted);
    weighted_hits += id == test_labels[j];
  }
  EXPECT_GT(weighted_hits, plain_hits + 5) << weighted_hits << " vs " << plain_hits;

  // The geodesic criterion without pose distances is an error.
  EXPECT_THROW(learn_hamming_weights(db, db_labels, queries, labels, o), Error);
  EXPECT_EQ(parse_weight_tying(weight_tying_name(WeightTying::layer_ring)), WeightTying::layer_ring);
  EXPECT_THROW(parse_weight_tying("sectors"), Error);
}

}  // namespace
}  // namespace mrf3d

#include <gtest/gtest.h>

#include <random>

#include "mrf3d/garment/cell_mismatch_rates.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "random_pose_database.h"

namespace mrf3d {
namespace {

// Queries: a pose's code turned by some sectors with layer 2 replaced by noise. Against their own pose the cells
// of layer 2 disagree half the time and the others never; against other (random) poses every cell about half the
// time. A database code as its own query, excluded from its own slot, counts only the other entries.
TEST(CellMismatchRates, NoisyLayerShowsAgainstTheOwnPoseOnly) {
  const GarmentCodeLayout l;
  const int poses = 12;
  const test::NoisyPoseSet set = test::noisy_pose_set(l, 5, poses, 40, 2, 2, 0.0);
  const HammingIndex& db = set.db;
  const std::vector<std::int64_t>& labels = set.labels;
  const std::vector<std::uint64_t>& queries = set.queries;
  const std::vector<std::int64_t>& query_labels = set.query_labels;
  const CellMismatchRates r = cell_mismatch_rates(db, labels, queries, query_labels);
  EXPECT_EQ(r.own_pairs, 40);
  EXPECT_EQ(r.other_pairs, 40 * (poses - 1));
  for (int layer = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring) {
      const std::size_t c = static_cast<std::size_t>(layer * l.rings + ring);
      if (layer == 2)
        EXPECT_NEAR(r.own[c], 0.5, 0.1);  // a fresh random bit against the true one
      else
        EXPECT_EQ(r.own[c], 0.0);
      EXPECT_NEAR(r.other[c], 0.5, 0.1);
    }

  std::vector<std::int64_t> self(labels.size());
  for (std::size_t i = 0; i < self.size(); ++i) self[i] = static_cast<std::int64_t>(i);
  const CellMismatchRates d = cell_mismatch_rates(db, labels, db.codes(), labels, self);
  EXPECT_EQ(d.own_pairs, 0);
  EXPECT_EQ(d.other_pairs, poses * (poses - 1));
  EXPECT_THROW(cell_mismatch_rates(db, std::span(labels).subspan(1), queries, query_labels), Error);
  EXPECT_THROW(cell_mismatch_rates(db, labels, queries, query_labels, std::span(self).subspan(0, 3)), Error);
}

}  // namespace
}  // namespace mrf3d

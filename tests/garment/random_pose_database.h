#pragma once
// A database of random garment codes, one per pose, and noisy queries of its poses (shared by the weight-learning
// and cell-mismatch tests).
#include <random>
#include <span>
#include <vector>

#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/util/random.h"

namespace mrf3d::test {

// One random code per pose (bits on with probability ½), added to `db` with id = label = pose; returns the codes.
inline std::vector<GarmentCode> random_pose_database(const GarmentCodeLayout& l, int poses, Rng& rng, HammingIndex& db,
                                                     std::vector<std::int64_t>& labels) {
  std::bernoulli_distribution half(0.5);
  std::vector<GarmentCode> codes;
  for (int p = 0; p < poses; ++p) {
    GarmentCode c(static_cast<std::size_t>(l.words()), 0);
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring)
          if (half(rng)) c[l.word(layer, ring, s)] |= std::uint64_t{1} << l.bit(layer, ring);
    const std::int64_t id = p;
    db.add(c, std::span(&id, 1));
    labels.push_back(p);
    codes.push_back(c);
  }
  return codes;
}

// Queries of the database's poses: query j has pose j mod codes.size(), its code with layers noisy_first …
// noisy_last replaced by fresh random bits and every other bit flipped with probability `flip`, turned by a random
// number of sectors; appended to `queries` and `labels`.
inline void noisy_pose_queries(const std::vector<GarmentCode>& codes, const GarmentCodeLayout& l, int count,
                               int noisy_first, int noisy_last, double flip, Rng& rng,
                               std::vector<std::uint64_t>& queries, std::vector<std::int64_t>& labels) {
  std::bernoulli_distribution half(0.5), rare(flip);
  std::uniform_int_distribution<int> any_shift(0, l.sectors - 1);
  for (int j = 0; j < count; ++j) {
    const int p = j % static_cast<int>(codes.size());
    GarmentCode c = codes[static_cast<std::size_t>(p)];
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring) {
          const std::uint64_t m = std::uint64_t{1} << l.bit(layer, ring);
          std::uint64_t& w = c[l.word(layer, ring, s)];
          if (layer >= noisy_first && layer <= noisy_last)
            w = half(rng) ? (w | m) : (w & ~m);
          else if (rare(rng))
            w ^= m;
        }
    c = rotate_sectors(c, l, any_shift(rng));
    queries.insert(queries.end(), c.begin(), c.end());
    labels.push_back(p);
  }
}

// A database of `poses` random codes and `count` noisy queries of them (noisy_pose_queries), drawn from one seed in
// that order: the set-up of the weight-learning and cell-mismatch tests.
struct NoisyPoseSet {
  HammingIndex db;                         // one code per pose, id = pose
  std::vector<std::int64_t> labels;        // per database code: its pose
  std::vector<GarmentCode> codes;          // the database codes
  std::vector<std::uint64_t> queries;      // count codes, flat
  std::vector<std::int64_t> query_labels;  // per query: its pose
};

inline NoisyPoseSet noisy_pose_set(const GarmentCodeLayout& l, std::uint64_t seed, int poses, int count,
                                   int noisy_first, int noisy_last, double flip) {
  NoisyPoseSet set{HammingIndex(l), {}, {}, {}, {}};
  Rng rng(seed);
  set.codes = random_pose_database(l, poses, rng, set.db, set.labels);
  noisy_pose_queries(set.codes, l, count, noisy_first, noisy_last, flip, rng, set.queries, set.query_labels);
  return set;
}

}  // namespace mrf3d::test

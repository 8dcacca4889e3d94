#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <utility>

#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/staged_weighted_distance.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "test_data.h"

namespace mrf3d {
namespace {

GarmentCode random_code(const GarmentCodeLayout& l, Rng& rng, double p = 0.5) {
  GarmentCode c(static_cast<std::size_t>(l.words()), 0);
  std::bernoulli_distribution bit(p);
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring)
        if (bit(rng)) c[l.word(layer, ring, s)] |= std::uint64_t{1} << l.bit(layer, ring);
  return c;
}

// Bit-by-bit reference of ‖R_s a ⊕ b‖₁ through code_bit.
int reference_distance(const GarmentCode& a, const GarmentCode& b, const GarmentCodeLayout& l, int s) {
  int d = 0;
  for (int sector = 0; sector < l.sectors; ++sector)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring)
        d += code_bit(a, l, layer, ring, ((sector - s) % l.sectors + l.sectors) % l.sectors) !=
             code_bit(b, l, layer, ring, sector);
  return d;
}

TEST(GarmentHamming, SectorShiftedCopyHasDistanceZero) {
  const GarmentCodeLayout l;
  Rng rng(1);
  for (int shift = 0; shift < l.sectors; ++shift) {
    const GarmentCode a = random_code(l, rng);
    const GarmentCode b = rotate_sectors(a, l, shift);
    int best = -1;
    EXPECT_EQ(rotation_invariant_hamming(a, b, l, &best), 0);
    EXPECT_EQ(best, shift);
    // Turning the other way back gives the original.
    EXPECT_EQ(rotate_sectors(b, l, -shift), a);
    EXPECT_GT(hamming_at_shift(a, b, l, shift + 1), 0);
  }
}

TEST(GarmentHamming, KernelMatchesBitByBitReference) {
  // The default layout (4 words per sector), one with padding and an odd word count (3 × 5 × 7), and two that take
  // the AVX2 kernel's other paths: sectors not a multiple of 4 (16 × 32 × 6) and more than 31 vectors per code,
  // where its byte counters are flushed (64 × 32 × 5).
  for (const GarmentCodeLayout l : {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}, GarmentCodeLayout{16, 9, 5},
                                    GarmentCodeLayout{16, 32, 6}, GarmentCodeLayout{64, 32, 5}}) {
    Rng rng(2);
    for (int trial = 0; trial < 5; ++trial) {
      const GarmentCode a = random_code(l, rng), b = random_code(l, rng, 0.3);
      const GarmentCode b2 = double_code(b);
      std::vector<int> all(static_cast<std::size_t>(l.sectors));
      hamming_all_shifts(a.data(), b2.data(), l, all.data());
      int best = 1 << 30;
      for (int s = 0; s < l.sectors; ++s) {
        const int ref = reference_distance(a, b, l, s);
        EXPECT_EQ(all[static_cast<std::size_t>(s)], ref) << "shift " << s;
        EXPECT_EQ(hamming_at_shift(a, b, l, s), ref);
        best = std::min(best, ref);
      }
      EXPECT_EQ(rotation_invariant_hamming(a, b, l), best);
    }
  }
  SUCCEED() << hamming_kernel_name();
}

TEST(GarmentHamming, EarlyAbandonedWeightedSumEqualsTheFullSumWithinTheCutoff) {
  // Layouts with 4 words per sector, padding and an odd sector count, and many sectors.
  for (const GarmentCodeLayout l :
       {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}, GarmentCodeLayout{16, 9, 5}, GarmentCodeLayout{8, 8, 96}}) {
    Rng rng(21);
    std::vector<float> weights(static_cast<std::size_t>(l.words()) * 64);
    std::uniform_real_distribution<float> u(0.0f, 2.0f);
    for (float& v : weights) v = u(rng);
    for (int trial = 0; trial < 40; ++trial) {
      // Near pairs (a turned and a few bits flipped: ties between shifts too) and far ones.
      const GarmentCode b = random_code(l, rng, trial % 3 == 0 ? 0.5 : 0.2);
      GarmentCode a = trial % 2 ? random_code(l, rng, 0.2) : rotate_sectors(b, l, trial);
      for (int f = 0; f < trial % 7; ++f) a[rng() % a.size()] ^= std::uint64_t{1} << (rng() % 64);
      int s_full = -1;
      rotation_invariant_hamming(a, b, l, &s_full);
      const float wfull = weighted_hamming_at_shift(a, b, l, s_full, weights);
      for (const float cutoff : {0.0f, 0.5f * wfull, wfull, std::nextafter(wfull, 0.0f), 2 * wfull,
                                 std::numeric_limits<float>::infinity()}) {
        const float wd = bounded_weighted_hamming_at_shift(a.data(), b.data(), l, s_full, weights.data(), cutoff);
        if (wfull <= cutoff)
          EXPECT_EQ(wd, wfull);
        else
          EXPECT_GT(wd, cutoff);
      }
    }
  }
}

// Weights tied over the sectors: the column kernel (per-column mismatch counts times the column weights) gives the
// per-bit weighted sum at every shift, up to float rounding; untied weights have no column weights.
TEST(GarmentHamming, ColumnWeightedSumEqualsThePerBitSumForTiedWeights) {
  for (const GarmentCodeLayout l : {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}, GarmentCodeLayout{16, 9, 5}}) {
    Rng rng(23);
    std::uniform_real_distribution<float> u(0.0f, 2.0f);
    std::vector<float> column(static_cast<std::size_t>(l.bits_per_sector()));
    for (float& v : column) v = u(rng);
    column[3] = 0;  // a zero weight counts nothing
    std::vector<float> weights(static_cast<std::size_t>(l.words()) * 64, 0.0f);
    for (int s = 0; s < l.sectors; ++s)
      for (int layer = 0; layer < l.layers; ++layer)
        for (int ring = 0; ring < l.rings; ++ring)
          weights[l.weight_index(layer, ring, s)] = column[static_cast<std::size_t>(layer * l.rings + ring)];
    const std::vector<float> tied = tied_column_weights(weights, l);
    ASSERT_EQ(tied, column);
    for (int trial = 0; trial < 10; ++trial) {
      const GarmentCode a = random_code(l, rng, trial % 2 ? 0.5 : 0.1), b = random_code(l, rng, 0.3);
      for (const int shift : {0, 1, l.sectors - 1, 2 * l.sectors + 3, -1}) {
        const float per_bit = weighted_hamming_at_shift(a, b, l, shift, weights);
        const float by_column = column_weighted_hamming_at_shift(a.data(), b.data(), l, shift, tied.data());
        EXPECT_NEAR(by_column, per_bit, 1e-5f * std::max(1.0f, per_bit)) << "shift " << shift;
      }
    }
    // One bit: its column weight, at the shift that keeps it in place, nothing when a and b agree.
    GarmentCode a(static_cast<std::size_t>(l.words()), 0), b = a;
    a[l.word(1, 2, 0)] |= std::uint64_t{1} << l.bit(1, 2);
    EXPECT_EQ(column_weighted_hamming_at_shift(a.data(), b.data(), l, 1, tied.data()),
              column[static_cast<std::size_t>(l.rings + 2)]);
    EXPECT_EQ(column_weighted_hamming_at_shift(a.data(), a.data(), l, 0, tied.data()), 0.0f);
    weights[l.weight_index(1, 2, l.sectors - 1)] += 0.5f;  // one sector differs: not tied
    EXPECT_TRUE(tied_column_weights(weights, l).empty());
    EXPECT_TRUE(tied_column_weights(std::vector<float>(5), l).empty());
  }
}

TEST(GarmentHamming, SectorCountProfileCountsEveryCell) {
  for (const GarmentCodeLayout l :
       {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}, GarmentCodeLayout{16, 9, 5}, GarmentCodeLayout{4, 4, 255}}) {
    Rng rng(22);
    const GarmentCode c = random_code(l, rng, 0.7);
    std::vector<std::uint8_t> p(static_cast<std::size_t>(l.bits_per_sector()) + 1, 77);  // + a guard byte
    sector_count_profile(c.data(), l, p.data());
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring) {
        int count = 0;
        for (int s = 0; s < l.sectors; ++s) count += code_bit(c, l, layer, ring, s);
        EXPECT_EQ(p[static_cast<std::size_t>(layer * l.rings + ring)], count);
      }
    EXPECT_EQ(p.back(), 77);  // nothing written past the profile
  }
}

TEST(GarmentHamming, UnitWeightsEqualPlainDistance) {
  const GarmentCodeLayout l;
  Rng rng(3);
  const std::vector<float> unit(static_cast<std::size_t>(l.words()) * 64, 1.0f);
  for (int trial = 0; trial < 10; ++trial) {
    const GarmentCode a = random_code(l, rng), b = random_code(l, rng);
    int s_plain = -1, s_weighted = -2;
    const int plain = rotation_invariant_hamming(a, b, l, &s_plain);
    EXPECT_EQ(weighted_rotation_invariant_hamming(a, b, l, unit, &s_weighted), static_cast<float>(plain));
    EXPECT_EQ(s_plain, s_weighted);
  }
  // A weight counts exactly where the bits differ.
  GarmentCode a(static_cast<std::size_t>(l.words()), 0), b = a;
  a[l.word(2, 3, 5)] |= std::uint64_t{1} << l.bit(2, 3);
  std::vector<float> w(unit.size(), 0.0f);
  w[l.weight_index(2, 3, 5)] = 2.5f;
  EXPECT_EQ(weighted_hamming_at_shift(a, b, l, 0, w), 2.5f);
  EXPECT_EQ(weighted_hamming_at_shift(a, b, l, 1, w), 0.0f);  // the set bit moved to sector 6
  EXPECT_THROW(weighted_hamming_at_shift(a, b, l, 0, std::vector<float>(7)), Error);
}

TEST(HammingIndex, SearchFindsShiftedCopiesInOrder) {
  const GarmentCodeLayout l;
  Rng rng(4);
  HammingIndex index(l);
  std::vector<GarmentCode> codes;
  for (int i = 0; i < 300; ++i) codes.push_back(random_code(l, rng));
  for (int i = 0; i < 300; ++i) {
    const std::int64_t id = 1000 + i;
    index.add(codes[static_cast<std::size_t>(i)], std::span(&id, 1));
  }
  ASSERT_EQ(index.ntotal(), 300);
  // Queries: entry 17 turned by 5 sectors, and entry 200 with 40 bits flipped.
  GarmentCode q = rotate_sectors(codes[17], l, 5);
  GarmentCode q2 = codes[200];
  for (int f = 0; f < 40; ++f) q2[static_cast<std::size_t>(f)] ^= std::uint64_t{1} << (f % 64);
  q.insert(q.end(), q2.begin(), q2.end());
  std::vector<float> d(2 * 3);
  std::vector<std::int64_t> labels(2 * 3);
  std::vector<int> shifts(2 * 3);
  index.search(q, 3, d, labels, HammingMetric::plain, shifts);
  EXPECT_EQ(labels[0], 1017);
  EXPECT_EQ(d[0], 0.0f);
  EXPECT_EQ(shifts[0], 5);
  EXPECT_LE(d[0], d[1]);
  EXPECT_LE(d[1], d[2]);
  EXPECT_EQ(labels[3], 1200);
  EXPECT_EQ(d[3], 40.0f);
  EXPECT_GT(d[4], 1500.0f);  // random codes are far apart
  // k beyond ntotal pads.
  HammingIndex small(l);
  const std::int64_t id = 7;
  small.add(codes[0], std::span(&id, 1));
  std::vector<float> d2(2);
  std::vector<std::int64_t> l2(2);
  small.search(codes[0], 2, d2, l2);
  EXPECT_EQ(l2[0], 7);
  EXPECT_EQ(l2[1], -1);
  EXPECT_TRUE(std::isinf(d2[1]));
  EXPECT_THROW(small.search(codes[0], 2, d2, l2, HammingMetric::weighted), Error);  // no weights
}

TEST(HammingIndex, SaveLoadRoundTripAndCorruptionIsRejected) {
  const GarmentCodeLayout l;
  Rng rng(5);
  HammingIndex index(l);
  for (int i = 0; i < 20; ++i) {
    const std::int64_t id = 3 * i;
    index.add(random_code(l, rng), std::span(&id, 1));
  }
  std::vector<float> w(static_cast<std::size_t>(l.words()) * 64, 0.5f);
  w[3] = 2;
  index.set_weights(w);
  index.metadata = R"({"feature":"direct"})";
  const auto dir = test::fresh_temp_dir("hamming_index");
  const auto path = dir / "db.idx";
  index.save(path);
  const HammingIndex back = HammingIndex::load(path);
  EXPECT_EQ(back.layout(), l);
  EXPECT_EQ(back.codes(), index.codes());
  EXPECT_EQ(back.ids(), index.ids());
  EXPECT_EQ(back.weights(), index.weights());
  EXPECT_EQ(back.metadata, index.metadata);

  // Flip one payload byte: the checksum catches it, and the message names the file.
  std::vector<char> bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  bytes[bytes.size() / 2] ^= 0x10;
  const auto bad = dir / "bad.idx";
  std::ofstream(bad, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  try {
    HammingIndex::load(bad);
    FAIL() << "a corrupted index was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.idx"), std::string::npos) << e.what();
  }
  // Truncated.
  std::ofstream(dir / "short.idx", std::ios::binary).write(bytes.data(), 40);
  EXPECT_THROW(HammingIndex::load(dir / "short.idx"), InputError);
  EXPECT_THROW(index.set_weights(std::vector<float>(w.size(), -1.0f)), Error);
}

}  // namespace
}  // namespace mrf3d

namespace mrf3d {
namespace {

// A garment-like code: a star-shaped body, cell inside when its ring is below a radius that varies smoothly with
// the layer and the sector (a family's profile, plus a per-code wobble and turn).
GarmentCode star_code(const GarmentCodeLayout& l, const std::vector<float>& profile, float wobble, float phase) {
  GarmentCode c(static_cast<std::size_t>(l.words()), 0);
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer) {
      const float phi = 6.2831853f * (static_cast<float>(s) + 0.5f) / static_cast<float>(l.sectors);
      const float r = profile[static_cast<std::size_t>(layer)] * (1.0f + wobble * std::cos(2 * phi + phase));
      for (int ring = 0; ring < l.rings; ++ring)
        if (static_cast<float>(ring) + 0.5f < r) c[l.word(layer, ring, s)] |= std::uint64_t{1} << l.bit(layer, ring);
    }
  return c;
}

std::vector<GarmentCode> star_codes(const GarmentCodeLayout& l, int n, Rng& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<GarmentCode> codes;
  for (int i = 0; i < n; ++i) {
    std::vector<float> profile(static_cast<std::size_t>(l.layers));
    for (float& r : profile) r = 2.0f + u(rng) * static_cast<float>(l.rings - 2);
    codes.push_back(star_code(l, profile, 0.4f * u(rng), 6.2831853f * u(rng)));
  }
  return codes;
}

TEST(GarmentHamming, ProfileBoundNeverExceedsAnyShift) {
  for (const GarmentCodeLayout l : {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}}) {
    Rng rng(11);
    std::vector<GarmentCode> codes = star_codes(l, 6, rng);
    for (int i = 0; i < 6; ++i) codes.push_back(random_code(l, rng, 0.2 + 0.1 * i));
    const int np = l.bits_per_sector();
    std::vector<std::uint8_t> pa(static_cast<std::size_t>(np)), pb(pa.size());
    for (std::size_t i = 0; i < codes.size(); ++i)
      for (std::size_t j = 0; j < codes.size(); ++j) {
        sector_count_profile(codes[i].data(), l, pa.data());
        sector_count_profile(codes[j].data(), l, pb.data());
        const int lb = profile_lower_bound(pa.data(), pb.data(), np);
        int best = 1 << 30;
        for (int s = 0; s < l.sectors; ++s) best = std::min(best, reference_distance(codes[i], codes[j], l, s));
        EXPECT_LE(lb, best) << i << " vs " << j;
        if (i == j) {
          EXPECT_EQ(lb, 0);
        }
      }
    // A shifted copy has the same profile; a cell count per column is what the bound sees.
    sector_count_profile(codes[0].data(), l, pa.data());
    sector_count_profile(rotate_sectors(codes[0], l, 3).data(), l, pb.data());
    EXPECT_EQ(pa, pb);
  }
}

// Exact mismatches of word group g (word g of every sector) at shift s.
int reference_group_distance(const GarmentCode& a, const GarmentCode& b, const GarmentCodeLayout& l, int s, int g) {
  int d = 0;
  for (int sector = 0; sector < l.sectors; ++sector)
    for (int j = 64 * g; j < std::min(64 * g + 64, l.bits_per_sector()); ++j) {
      const int layer = j / l.rings, ring = j % l.rings;
      d += code_bit(a, l, layer, ring, ((sector - s) % l.sectors + l.sectors) % l.sectors) !=
           code_bit(b, l, layer, ring, sector);
    }
  return d;
}

TEST(GarmentHamming, MixedBoundsNeverExceedTheShiftDistance) {
  for (const GarmentCodeLayout l : {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}, GarmentCodeLayout{16, 32, 6}}) {
    Rng rng(21);
    std::vector<GarmentCode> codes = star_codes(l, 5, rng);
    for (int i = 0; i < 4; ++i) codes.push_back(random_code(l, rng, 0.2 + 0.2 * i));
    codes.push_back(rotate_sectors(codes[1], l, 2));  // a turned copy: bound 0 at its shift
    const int w = l.words(), wps = l.words_per_sector(), np = l.bits_per_sector(), S = l.sectors;
    std::vector<std::uint8_t> pa(static_cast<std::size_t>(np)), pb(pa.size()), ca(static_cast<std::size_t>(w)),
        cqs(static_cast<std::size_t>(S * w));
    std::vector<int> pg(static_cast<std::size_t>(wps)), lb(static_cast<std::size_t>(S)),
        lbg(static_cast<std::size_t>(S * wps));
    for (std::size_t i = 0; i < codes.size(); ++i)
      for (std::size_t j = 0; j < codes.size(); ++j) {
        const GarmentCode b2 = double_code(codes[j]);
        sector_count_profile(codes[i].data(), l, pa.data());
        sector_count_profile(codes[j].data(), l, pb.data());
        EXPECT_EQ(group_profile_bounds(pa.data(), pb.data(), l, pg.data()),
                  profile_lower_bound(pa.data(), pb.data(), np));
        group_word_popcounts(codes[i].data(), l, ca.data());
        shifted_group_word_popcounts(codes[j].data(), l, cqs.data());
        mixed_count_bounds_all_shifts(ca.data(), pg.data(), cqs.data(), l, lb.data(), lbg.data());
        int dmin = std::numeric_limits<int>::max(), smin = -1;
        for (int s = 0; s < S; ++s) {
          const int ref = reference_distance(codes[i], codes[j], l, s);
          if (ref < dmin) {
            dmin = ref;
            smin = s;
          }
          EXPECT_LE(lb[static_cast<std::size_t>(s)], ref) << i << " vs " << j << " shift " << s;
          int sum = 0;
          for (int g = 0; g < wps; ++g) {
            const int term = lbg[static_cast<std::size_t>(s * wps + g)];
            EXPECT_LE(term, reference_group_distance(codes[i], codes[j], l, s, g)) << "group " << g;
            EXPECT_GE(term, pg[static_cast<std::size_t>(g)]);  // the max with the group's profile bound
            // The count part: the group's per-sector popcount differences at this shift.
            int counts = 0;
            for (int sector = 0; sector < S; ++sector)
              counts += std::abs(std::popcount(codes[i][static_cast<std::size_t>(sector * wps + g)]) -
                                 std::popcount(codes[j][static_cast<std::size_t>(((sector + s) % S) * wps + g)]));
            EXPECT_EQ(term, std::max(pg[static_cast<std::size_t>(g)], counts));
            sum += term;
          }
          EXPECT_EQ(lb[static_cast<std::size_t>(s)], sum);
          EXPECT_EQ(hamming_words(codes[i].data(), b2.data() + s * wps, w), ref);
        }
        // The ladder: the exact minimum and smallest minimising shift when ≤ lim, else a value > lim.
        for (const int lim : {std::numeric_limits<int>::max(), dmin + 7, dmin, dmin - 1, dmin / 2}) {
          int shift = 99;
          std::int64_t computed = 0;
          const int d = bounded_min_shift_distance(codes[i].data(), b2.data(), l, lb.data(), lbg.data(), lim, S, &shift,
                                                   &computed);
          if (dmin <= lim) {
            EXPECT_EQ(d, dmin) << i << " vs " << j << " lim " << lim;
            EXPECT_EQ(shift, smin) << i << " vs " << j << " lim " << lim;
          } else {
            EXPECT_GT(d, lim);
            EXPECT_EQ(shift, -1);
          }
          EXPECT_LE(computed, S);
          // With no single shifts allowed after the first, it either gives up or still answers exactly.
          shift = 99;
          const int d0 = bounded_min_shift_distance(codes[i].data(), b2.data(), l, lb.data(), lbg.data(), lim, 0,
                                                    &shift, &computed);
          if (shift != -2) {
            EXPECT_EQ(shift, dmin <= lim ? smin : -1);
            if (dmin <= lim) {
              EXPECT_EQ(d0, dmin);
            }
          }
        }
      }
    // The batched profile bounds equal the single ones.
    std::vector<std::uint8_t> profiles(codes.size() * static_cast<std::size_t>(np)), wq(static_cast<std::size_t>(np));
    for (std::size_t i = 0; i < codes.size(); ++i)
      sector_count_profile(codes[i].data(), l, profiles.data() + i * static_cast<std::size_t>(np));
    for (auto& v : wq) v = static_cast<std::uint8_t>(rng() % 128);
    // The bounds of a run of codes against 1, 3, 6 and all the queries (one query alone, and queries left over from
    // groups of four, take their own kernel paths), written with a row stride; weighted: times the scale.
    const std::size_t nc = codes.size(), stride = nc + 3;
    const float scale = 0.375f;
    for (const int nq : {1, 3, 6, static_cast<int>(nc)}) {
      std::vector<float> plain(static_cast<std::size_t>(nq) * stride, -1.0f), weighted = plain;
      profile_lower_bounds(profiles.data(), nc, profiles.data(), nq, np, plain.data(), stride);
      weighted_profile_lower_bounds(profiles.data(), nc, profiles.data(), nq, wq.data(), np, scale, weighted.data(),
                                    stride);
      for (int q = 0; q < nq; ++q)
        for (std::size_t c = 0; c < stride; ++c) {
          const std::size_t o = static_cast<std::size_t>(q) * stride + c;
          if (c >= nc) {  // past the run: untouched
            EXPECT_EQ(plain[o], -1.0f);
            EXPECT_EQ(weighted[o], -1.0f);
            continue;
          }
          const std::uint8_t* pa = profiles.data() + c * static_cast<std::size_t>(np);
          const std::uint8_t* pq = profiles.data() + static_cast<std::size_t>(q) * static_cast<std::size_t>(np);
          EXPECT_EQ(plain[o], static_cast<float>(profile_lower_bound(pa, pq, np)));
          EXPECT_EQ(weighted[o], scale * static_cast<float>(weighted_profile_lower_bound(pa, pq, wq.data(), np)));
        }
    }
  }
}

// Near-duplicate poses (the real databases: one grasp point under several materials) give codes whose profile
// bounds are all close; the per-shift ladder must still return the full scan's results.
// Searches `queries` with pruning off (the full Φ-shift scan) and on; returns both searches' statistics after
// checking that distances, labels and shifts are equal.
std::pair<HammingSearchStats, HammingSearchStats> expect_pruned_equals_full(HammingIndex& index,
                                                                            std::span<const std::uint64_t> queries,
                                                                            std::size_t nq, int k, HammingMetric m,
                                                                            const std::string& what) {
  std::vector<float> d0(nq * k), d1(nq * k);
  std::vector<std::int64_t> l0(nq * k), l1(nq * k);
  std::vector<int> s0(nq * k), s1(nq * k);
  HammingSearchStats full, pruned;
  index.set_pruning(false);
  index.search(queries, k, d0, l0, m, s0, &full);
  index.set_pruning(true);
  index.search(queries, k, d1, l1, m, s1, &pruned);
  EXPECT_EQ(d0, d1) << what;
  EXPECT_EQ(l0, l1) << what;
  EXPECT_EQ(s0, s1) << what;
  // The batched search (queries in blocks, code-major bounds) equals searching the queries one by one.
  const std::size_t w = static_cast<std::size_t>(index.words()), kk = static_cast<std::size_t>(k);
  for (std::size_t q = 0; q < nq; ++q) {
    std::vector<float> d(kk);
    std::vector<std::int64_t> lab(kk);
    std::vector<int> sh(kk);
    index.search(queries.subspan(q * w, w), k, d, lab, m, sh);
    for (std::size_t j = 0; j < kk; ++j) {
      EXPECT_EQ(d[j], d1[q * kk + j]) << what << " query " << q;
      EXPECT_EQ(lab[j], l1[q * kk + j]) << what << " query " << q;
      EXPECT_EQ(sh[j], s1[q * kk + j]) << what << " query " << q;
    }
  }
  return {full, pruned};
}

TEST(HammingIndex, PrunedSearchEqualsFullScanWithNearDuplicates) {
  for (const GarmentCodeLayout l : {GarmentCodeLayout{}, GarmentCodeLayout{3, 5, 7}}) {
    Rng rng(31);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    HammingIndex index(l);
    std::vector<GarmentCode> db;
    std::vector<std::pair<std::vector<float>, float>> bodies;  // profile, wobble
    for (int body = 0; body < 40; ++body) {
      std::vector<float> profile(static_cast<std::size_t>(l.layers));
      for (float& r : profile) r = 2.0f + u(rng) * static_cast<float>(l.rings - 2);
      const float wobble = 0.2f + 0.2f * u(rng);
      bodies.emplace_back(profile, wobble);
      // Variants: the same body with its wobble turned by a fraction of a sector (nearly the same profile, so the
      // profile bound cannot tell them apart) and a few flipped cells; the first variant twice (ties).
      for (int variant = 0; variant < 5; ++variant) {
        GarmentCode c = star_code(l, profile, wobble, 6.2831853f * u(rng));
        if (variant == 4) c = db[db.size() - 4];
        for (int f = 0; f < variant; ++f) {
          const int s = static_cast<int>(rng() % static_cast<std::uint64_t>(l.sectors));
          const int layer = static_cast<int>(rng() % static_cast<std::uint64_t>(l.layers));
          const int ring = static_cast<int>(rng() % static_cast<std::uint64_t>(l.rings));
          c[l.word(layer, ring, s)] ^= std::uint64_t{1} << l.bit(layer, ring);
        }
        const std::int64_t id = static_cast<std::int64_t>(db.size());
        index.add(c, std::span(&id, 1));
        db.push_back(std::move(c));
      }
    }
    for (int i = 0; i < 10; ++i) {  // random codes: the Φ-shift kernel path of the ladder
      const std::int64_t id = 900 + i;
      index.add(random_code(l, rng), std::span(&id, 1));
    }
    std::vector<std::uint64_t> queries;
    for (int q = 0; q < 16; ++q) {  // another variant of a database body (not in the database), turned
      const auto& [profile, wobble] = bodies[static_cast<std::size_t>(q * 2)];
      GarmentCode c = rotate_sectors(star_code(l, profile, wobble, 6.2831853f * u(rng)), l, 3 * q);
      for (int f = 0; f < q; ++f) c[static_cast<std::size_t>(rng() % c.size())] ^= std::uint64_t{1} << (rng() % 8);
      queries.insert(queries.end(), c.begin(), c.end());
    }
    const GarmentCode r = random_code(l, rng);
    queries.insert(queries.end(), r.begin(), r.end());
    const std::size_t nq = queries.size() / static_cast<std::size_t>(l.words());
    // Tied weights, then weights per bit (untied: every sector its own).
    std::uniform_real_distribution<float> uw(0.1f, 2.0f);
    for (const bool tied : {true, false}) {
      std::vector<float> weights(static_cast<std::size_t>(l.words()) * 64, 0.0f);
      for (int j = 0; j < l.bits_per_sector(); ++j) {
        const float v = uw(rng);
        for (int s = 0; s < l.sectors; ++s)
          weights[static_cast<std::size_t>(s * l.words_per_sector() * 64 + j)] = tied ? v : uw(rng);
      }
      index.set_weights(weights);
      for (const HammingMetric m : {HammingMetric::plain, HammingMetric::weighted})
        for (const int k : {1, 5}) {
          const std::string what = std::string(m == HammingMetric::plain ? "plain" : "weighted") +
                                   " k=" + std::to_string(k) + " layers=" + std::to_string(l.layers);
          const auto [full, pruned] = expect_pruned_equals_full(index, queries, nq, k, m, what);
          EXPECT_EQ(full.shifts, full.scanned * l.sectors) << what;
          // (Shifts include those the ladder started and abandoned for codes it then rejected, so they are not
          // bounded by the scored codes' Φ each; the pruned search still never does the full scan's shift work.)
          EXPECT_LT(pruned.shifts, full.shifts) << what;
        }
      // Coverage: on the garment-like queries (not the random one, whose candidates all take the Φ-shift kernel)
      // the plain search's ladder ran on many codes, rejecting or scoring them with a fraction of their shifts, so
      // the equalities above test it.
      const std::size_t nstar = nq - 1;
      std::vector<float> d(nstar);
      std::vector<std::int64_t> lab(nstar);
      HammingSearchStats st;
      index.search(std::span(queries).subspan(0, nstar * static_cast<std::size_t>(l.words())), 1, d, lab,
                   HammingMetric::plain, {}, &st);
      EXPECT_GT(st.exact, static_cast<std::int64_t>(nstar));  // more than the seeds (an empty heap: all shifts)
      EXPECT_GT(st.ladder, st.exact / 2) << "layers=" << l.layers;
      if (staged_shift_kernel(l) != nullptr) {
        // The staged kernel ran instead of the ladder (it starts every shift of its codes): it rejected some codes
        // part-way, so fewer got an exact distance than the seeds and the staged codes together.
        EXPECT_LT(st.exact, static_cast<std::int64_t>(nstar) + st.ladder) << "layers=" << l.layers;
      } else {
        EXPECT_LT(st.shifts, (st.exact + st.ladder) * l.sectors / 2) << "layers=" << l.layers;
      }
    }
  }
}

TEST(HammingIndex, PrunedSearchEqualsFullScan) {
  const GarmentCodeLayout l;
  Rng rng(12);
  const std::vector<GarmentCode> db = star_codes(l, 400, rng);
  HammingIndex index(l);
  for (std::size_t i = 0; i < db.size(); ++i) {
    const std::int64_t id = 1000 + static_cast<std::int64_t>(i);
    index.add(db[i], std::span(&id, 1));
  }
  // Duplicates (ties: insertion order must survive pruning) and random codes (nothing to prune) too.
  for (int i = 0; i < 20; ++i) {
    const std::int64_t id = 5000 + i;
    index.add(i % 2 ? db[static_cast<std::size_t>(i)] : random_code(l, rng), std::span(&id, 1));
  }
  // Weights tied over the sectors (as learn_hamming_weights makes them), with a little per-sector variation.
  std::vector<float> weights(static_cast<std::size_t>(l.words()) * 64);
  std::uniform_real_distribution<float> u(0.1f, 2.0f), jitter(0.95f, 1.05f);
  for (int j = 0; j < l.bits_per_sector(); ++j) {
    const float w = u(rng);
    for (int s = 0; s < l.sectors; ++s)
      weights[static_cast<std::size_t>(s * l.words_per_sector() * 64 + j)] = w * jitter(rng);
  }
  index.set_weights(weights);
  // Queries: database codes turned and with flipped bits, fresh star codes, one random code.
  std::vector<std::uint64_t> queries;
  for (int q = 0; q < 12; ++q) {
    GarmentCode c = rotate_sectors(db[static_cast<std::size_t>(q * 31)], l, q);
    for (int f = 0; f < 40; ++f) c[static_cast<std::size_t>(rng() % c.size())] ^= std::uint64_t{1} << (rng() % 64);
    queries.insert(queries.end(), c.begin(), c.end());
  }
  for (const GarmentCode& c : star_codes(l, 4, rng)) queries.insert(queries.end(), c.begin(), c.end());
  const GarmentCode r = random_code(l, rng);
  queries.insert(queries.end(), r.begin(), r.end());
  const std::size_t nq = queries.size() / static_cast<std::size_t>(l.words());
  for (const HammingMetric m : {HammingMetric::plain, HammingMetric::weighted})
    for (const int k : {1, 5}) {
      const std::string what =
          std::string(m == HammingMetric::plain ? "plain" : "weighted") + " k=" + std::to_string(k);
      const auto [full, pruned] = expect_pruned_equals_full(index, queries, nq, k, m, what);
      EXPECT_EQ(full.exact, full.scanned);
      EXPECT_EQ(pruned.scanned, full.scanned);
      // Star codes differ in their profiles: most of the database is pruned.
      EXPECT_LT(pruned.exact, full.scanned / 2) << what;
    }
}

// Many queries against a database of several blocks: query blocks and chunks, parallel database blocks and the
// merge of their hits must give the full scan's results, and the same as one query at a time.
TEST(HammingIndex, BatchedSearchOverSeveralBlocksEqualsFullScan) {
  const GarmentCodeLayout l;
  Rng rng(41);
  const std::vector<GarmentCode> db = star_codes(l, 2600, rng);  // more than one 2048-code block
  HammingIndex index(l);
  for (std::size_t i = 0; i < db.size(); ++i) {
    const std::int64_t id = static_cast<std::int64_t>(i);
    index.add(db[i], std::span(&id, 1));
  }
  for (int i = 0; i < 8; ++i) {  // duplicates across the block boundary (ties)
    const std::int64_t id = 9000 + i;
    index.add(db[static_cast<std::size_t>(i * 5)], std::span(&id, 1));
  }
  std::vector<float> weights(static_cast<std::size_t>(l.words()) * 64);
  std::uniform_real_distribution<float> u(0.2f, 2.0f);
  for (int j = 0; j < l.bits_per_sector(); ++j) {
    const float v = u(rng);
    for (int s = 0; s < l.sectors; ++s) weights[static_cast<std::size_t>(s * l.words_per_sector() * 64 + j)] = v;
  }
  index.set_weights(weights);
  std::vector<std::uint64_t> queries;
  for (int q = 0; q < 70; ++q) {  // more than one 64-query chunk, not a multiple of the 8-query block
    GarmentCode c = rotate_sectors(db[static_cast<std::size_t>((q * 37) % 2600)], l, q % 16);
    for (int f = 0; f < q % 9; ++f) c[static_cast<std::size_t>(rng() % c.size())] ^= std::uint64_t{1} << (rng() % 64);
    queries.insert(queries.end(), c.begin(), c.end());
  }
  const std::size_t nq = queries.size() / static_cast<std::size_t>(l.words());
  // k + 3 seeds: up to 16 picked by the insertion pass (k = 13 its largest), more by the partial sort (k = 20).
  for (const HammingMetric m : {HammingMetric::plain, HammingMetric::weighted})
    for (const int k : {1, 5, 13, 20}) {
      const std::string what =
          std::string(m == HammingMetric::plain ? "plain" : "weighted") + " k=" + std::to_string(k);
      const auto [full, pruned] = expect_pruned_equals_full(index, queries, nq, k, m, what);
      EXPECT_LT(pruned.exact, full.scanned / 4) << what;
    }
}

TEST(GarmentHamming, StagedDistanceEqualsAllShiftsAndRejectsOnlyBeyondTheLimit) {
  // Every word group counted in some order: the distances of every shift are hamming_all_shifts'; with a limit
  // below the minimum the code is rejected, with any limit at or above it never (the staged bounds are lower bounds).
  const GarmentCodeLayout l;  // 16 × 16 × 16
  ASSERT_TRUE(staged_shift_distance_layout(l));
  Rng rng(11);
  const int order[4] = {2, 1, 3, 0};
  for (int trial = 0; trial < 40; ++trial) {
    GarmentCode a = random_code(l, rng), b = random_code(l, rng);
    if (trial % 2) {  // near codes (garment-like distances): b a turned copy of a with a few flips
      b = rotate_sectors(a, l, trial % 16);
      for (int f = 0; f < trial; ++f) b[rng() % b.size()] ^= std::uint64_t{1} << (rng() % 64);
    }
    const GarmentCode b2 = double_code(b);
    std::vector<int> want(16);
    hamming_all_shifts(a.data(), b2.data(), l, want.data());
    const int best = *std::min_element(want.begin(), want.end());
    std::vector<std::uint64_t> agm(a.size()), bgm2(2 * b.size());
    to_group_major(a.data(), l, agm.data());
    to_group_major_doubled(b.data(), l, bgm2.data());
    std::vector<std::uint8_t> pa(256), pb(256);
    sector_count_profile(a.data(), l, pa.data());
    sector_count_profile(b.data(), l, pb.data());
    for (const int lim : {best - 1, best, best + 7, 1 << 30}) {
      std::vector<int> d(16, -1);
      int shift = -2;
      const int got =
          staged_min_shift_distance(agm.data(), bgm2.data(), l, pa.data(), pb.data(), order, lim, &shift, d.data());
      if (lim < best) {
        // Rejected part-way, or counted to the end: either way no distance at or below the limit.
        if (shift >= 0) {
          EXPECT_GT(got, lim) << trial;
        }
        continue;
      }
      ASSERT_GE(shift, 0) << "trial " << trial << " lim " << lim;
      EXPECT_EQ(got, best) << trial;
      EXPECT_EQ(d, want) << trial;
      EXPECT_EQ(d[static_cast<std::size_t>(shift)], best);
      EXPECT_EQ(shift, static_cast<int>(std::min_element(want.begin(), want.end()) - want.begin()));
    }
  }
  // Another layout is refused.
  GarmentCodeLayout other;
  other.layers = 8;
  std::vector<std::uint64_t> x(static_cast<std::size_t>(2 * other.words()));
  std::vector<std::uint8_t> p(static_cast<std::size_t>(other.bits_per_sector()));
  int shift = 0;
  std::vector<int> d(static_cast<std::size_t>(other.sectors));
  EXPECT_FALSE(staged_shift_distance_layout(other));
  EXPECT_EQ(staged_shift_kernel(other), nullptr);
  EXPECT_THROW(staged_min_shift_distance(x.data(), x.data(), other, p.data(), p.data(), order, 0, &shift, d.data()),
               Error);
}

TEST(GarmentHamming, StagedWeightedKernelAcceptsExactlyWhenTheQuantisedSumAtTheBestShiftIsWithinTheLimit) {
  // Against references built from other functions: the plain distances of hamming_all_shifts, ŝ their first
  // minimum, Q(ŝ) = Σ_j wq[j]·c_j(ŝ) with c_j from column_mismatch_counts and the total from
  // weighted_profile_lower_bound. Accepted exactly when Q(ŝ) ≤ lim, whatever the early outs did; then the distances,
  // ŝ and Q(ŝ) are the references'.
  const GarmentCodeLayout l;
  Rng rng(23);
  auto form = std::make_unique<StagedWeightedQuery>();
  for (int trial = 0; trial < 80; ++trial) {
    // Garment-like codes (empty outer rings, full inner ones: the kernel skips those columns) and random ones.
    GarmentCode a = trial % 4 == 3 ? random_code(l, rng) : star_codes(l, 1, rng)[0], b;
    if (trial % 2) {  // near codes: b a turned copy of a with a few flips
      b = rotate_sectors(a, l, trial % 16);
      for (int f = 0; f < trial; ++f) b[rng() % b.size()] ^= std::uint64_t{1} << (rng() % 64);
    } else {
      b = trial % 4 == 2 ? random_code(l, rng) : star_codes(l, 1, rng)[0];
    }
    std::vector<std::uint8_t> wq8(256);
    for (std::uint8_t& v : wq8) v = static_cast<std::uint8_t>(rng() % 128);
    if (trial % 5 == 0) wq8[static_cast<std::size_t>(trial)] = 127;  // the largest weight
    const GarmentCode b2 = double_code(b);
    std::vector<int> want(16);
    hamming_all_shifts(a.data(), b2.data(), l, want.data());
    const int best = static_cast<int>(std::min_element(want.begin(), want.end()) - want.begin());
    std::vector<int> counts(256);
    column_mismatch_counts(a.data(), b.data(), l, best, counts.data());
    int qb = 0;
    for (std::size_t j = 0; j < 256; ++j) qb += wq8[j] * counts[j];
    std::vector<std::uint16_t> acm(256);
    to_column_major(a.data(), l, acm.data());
    std::vector<std::uint8_t> pa(256), pb(256);
    sector_count_profile(a.data(), l, pa.data());
    sector_count_profile(b.data(), l, pb.data());
    prepare_staged_weighted_query(b.data(), l, pb.data(), wq8.data(), form.get());
    // The form: every pair with a weighted column that is neither empty nor full in b, once, by descending
    // potential (in steps of 128), then padding.
    ASSERT_EQ(form->pairs % 16, 0);
    auto potential = [&](int p) {
      return wq8[2 * p] * std::min<int>(pb[2 * p], 16 - pb[2 * p]) +
             wq8[2 * p + 1] * std::min<int>(pb[2 * p + 1], 16 - pb[2 * p + 1]);
    };
    std::vector<int> seen(128, 0);
    int active = 0, last_level = 1 << 20;
    for (int p = 0; p < 128; ++p) active += potential(p) > 0;
    ASSERT_GE(form->pairs, active);
    ASSERT_LT(form->pairs, active + 16);
    for (int i = 0; i < active; ++i) {
      const int p = form->pair[i];
      ++seen[static_cast<std::size_t>(p)];
      ASSERT_GT(potential(p), 0) << p;
      ASSERT_LE(std::min(15, potential(p) / 128), last_level) << i;
      last_level = std::min(15, potential(p) / 128);
    }
    for (int i = active; i < form->pairs; ++i) EXPECT_EQ(form->weights[i], 0u);
    EXPECT_EQ(*std::max_element(seen.begin(), seen.end()), active > 0 ? 1 : 0);
    const int total = weighted_profile_lower_bound(pa.data(), pb.data(), wq8.data(), 256);
    ASSERT_LE(total, qb);
    for (const int lim : {0, total, qb / 2, qb - 1, qb, qb + 1, qb + 50000, 1 << 29}) {
      std::vector<int> d(16, -7);
      int shift = -2, q = -3;
      const int got = staged_weighted_min_shift(acm.data(), a.data(), b2.data(), l, pa.data(), *form, total, lim,
                                                &shift, &q, d.data());
      if (lim < qb) {
        EXPECT_EQ(got, -1) << trial << " lim " << lim;
        EXPECT_EQ(shift, -1) << trial << " lim " << lim;
        continue;
      }
      ASSERT_EQ(shift, best) << "trial " << trial << " lim " << lim;
      EXPECT_EQ(got, want[static_cast<std::size_t>(best)]) << trial;
      EXPECT_EQ(q, qb) << trial;
      EXPECT_EQ(d, want) << trial;
    }
  }
  // The rotations against a bit-by-bit reference: column j of b turned by s, bit ψ = cell (j, sector ψ + s).
  const GarmentCode c = random_code(l, rng);
  std::vector<std::uint32_t> rot(2048);
  to_column_major_rotations(c.data(), l, rot.data());
  for (int p = 0; p < 128; ++p)
    for (int s = 0; s < 16; ++s)
      for (int half = 0; half < 2; ++half) {
        const int j = 2 * p + half;
        std::uint32_t want = 0;
        for (int psi = 0; psi < 16; ++psi)
          want |= static_cast<std::uint32_t>(code_bit(c, l, j / 16, j % 16, (psi + s) % 16)) << psi;
        ASSERT_EQ((rot[static_cast<std::size_t>(p * 16 + s)] >> (16 * half)) & 0xffffu, want) << p << " " << s;
      }
  // Another layout is refused.
  GarmentCodeLayout other;
  other.layers = 8;
  EXPECT_EQ(staged_weighted_kernel(other), nullptr);
  std::vector<std::uint64_t> code(static_cast<std::size_t>(2 * other.words()));
  std::vector<std::uint8_t> p(256);
  EXPECT_THROW(to_column_major_rotations(code.data(), other, rot.data()), Error);
  EXPECT_THROW(prepare_staged_weighted_query(code.data(), other, p.data(), p.data(), form.get()), Error);
  std::vector<std::uint16_t> acm(256);
  std::vector<int> d(16);
  int shift = 0, q = 0;
  EXPECT_THROW(staged_weighted_min_shift(acm.data(), code.data(), code.data(), other, p.data(), *form, 0, 0, &shift, &q,
                                         d.data()),
               Error);
}

}  // namespace
}  // namespace mrf3d

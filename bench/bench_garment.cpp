#include "bench_garment.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "mrf3d/garment/compute_garment_feature.h"
#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d::bench {
namespace {

using Clock = std::chrono::steady_clock;

// A hanging garment stand-in: an elliptic closed surface swept along a (z, radius) profile below the origin.
TriangleMesh hanging_shape() {
  const std::vector<std::pair<float, float>> profile{{0, 0.03f},      {-0.15f, 0.2f}, {-0.3f, 0.14f},
                                                     {-0.45f, 0.22f}, {-0.6f, 0.16f}, {-0.7f, 0.1f}};
  const int segments = 96, rings = static_cast<int>(profile.size());
  const float aspect = 0.45f;
  Points3f v(rings * segments + 2, 3);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const float a = 2 * std::numbers::pi_v<float> * s / segments;
      v.row(r * segments + s) << profile[r].second * std::cos(a), aspect * profile[r].second * std::sin(a),
          profile[r].first;
    }
  const int top = rings * segments, bottom = top + 1;
  v.row(top) << 0, 0, profile.front().first;
  v.row(bottom) << 0, 0, profile.back().first;
  std::vector<int> t;
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int a = r * segments + s, b = r * segments + (s + 1) % segments;
      t.insert(t.end(), {a, a + segments, b, b, a + segments, b + segments});
    }
  for (int s = 0; s < segments; ++s) {
    t.insert(t.end(), {top, s, (s + 1) % segments});
    t.insert(t.end(), {bottom, (rings - 1) * segments + (s + 1) % segments, (rings - 1) * segments + s});
  }
  Triangles3i tri(static_cast<Eigen::Index>(t.size() / 3), 3);
  for (std::size_t i = 0; i < t.size(); ++i)
    tri(static_cast<Eigen::Index>(i / 3), static_cast<Eigen::Index>(i % 3)) = t[i];
  return TriangleMesh(std::move(v), std::move(tri));
}

std::vector<std::uint64_t> random_codes(std::size_t n, std::size_t words, Rng& rng) {
  std::vector<std::uint64_t> c(n * words);
  for (auto& w : c) w = rng();
  return c;
}

// Garment-like codes: star-shaped bodies whose radius varies smoothly down the layers (a random walk) and around
// the axis (two harmonics), as a hanging garment's cylinder code does. Queries are database bodies seen again with
// a small change of shape and an arbitrary turn (a reconstruction of a pose that is in the database).
struct StarBody {
  std::vector<float> profile;  // radius per layer, in rings
  float a1, p1, a2, p2;        // harmonic amplitudes (relative) and phases
};

StarBody random_star(const GarmentCodeLayout& l, Rng& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  StarBody b{{}, 0.3f * u(rng), 6.2831853f * u(rng), 0.3f * u(rng), 6.2831853f * u(rng)};
  float r = 2.0f + u(rng) * static_cast<float>(l.rings - 4);
  for (int layer = 0; layer < l.layers; ++layer) {
    r = std::clamp(r + 3.0f * (u(rng) - 0.5f), 1.0f, static_cast<float>(l.rings));
    b.profile.push_back(r);
  }
  return b;
}

GarmentCode star_code(const GarmentCodeLayout& l, const StarBody& b, float turn) {
  GarmentCode c(static_cast<std::size_t>(l.words()), 0);
  for (int s = 0; s < l.sectors; ++s) {
    const float phi = 6.2831853f * (static_cast<float>(s) + 0.5f) / static_cast<float>(l.sectors) + turn;
    const float m = 1.0f + b.a1 * std::cos(phi - b.p1) + b.a2 * std::cos(2 * phi - b.p2);
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring)
        if (static_cast<float>(ring) + 0.5f < m * b.profile[static_cast<std::size_t>(layer)])
          c[l.word(layer, ring, s)] |= std::uint64_t{1} << l.bit(layer, ring);
  }
  return c;
}

void garment_like_codes(const GarmentCodeLayout& l, std::size_t n, std::size_t nq, Rng& rng,
                        std::vector<std::uint64_t>& db, std::vector<std::uint64_t>& queries) {
  std::vector<StarBody> bodies;
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (std::size_t i = 0; i < n; ++i) {
    bodies.push_back(random_star(l, rng));
    const GarmentCode c = star_code(l, bodies.back(), 0);
    db.insert(db.end(), c.begin(), c.end());
  }
  for (std::size_t q = 0; q < nq; ++q) {
    StarBody b = bodies[std::uniform_int_distribution<std::size_t>(0, n - 1)(rng)];
    for (float& r : b.profile) r = std::max(1.0f, r + 0.6f * (u(rng) - 0.5f));
    b.a1 += 0.04f * (u(rng) - 0.5f);
    b.a2 += 0.04f * (u(rng) - 0.5f);
    const GarmentCode c = star_code(l, b, 6.2831853f * u(rng));
    queries.insert(queries.end(), c.begin(), c.end());
  }
}

// CPU seconds used by the process (all threads): on a shared machine wall time overstates the cost.
double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct ScanFigures {
  double exact_fraction;         // share of the codes that got an exact distance at some shift (1 without pruning)
  double shift_fraction;         // share of the code × shift pairs whose exact distance was computed
  double codes_per_s;            // database codes scanned per wall second (all Φ shifts each)
  double code_shifts_per_s;      // codes × shifts per wall second
  double codes_per_cpu_s;        // codes per CPU second (= per core, whatever the machine's load)
  double code_shifts_per_cpu_s;  // codes × shifts per CPU second
  double ms_per_query;           // one query against the whole database (wall)
  double ladder_fraction;        // share of the codes that went through the shift ladder
};

// All queries in one search call (batched: the index computes each code's profile bounds for blocks of queries at
// once) or one query per call (batched = false: the figure of a single recognition).
ScanFigures scan(const HammingIndex& index, const std::vector<std::uint64_t>& queries, HammingMetric metric,
                 bool batched = true) {
  const std::size_t w = static_cast<std::size_t>(index.words()), nq = queries.size() / w;
  std::vector<float> d(nq);
  std::vector<std::int64_t> l(nq);
  index.search(std::span(queries).subspan(0, w), 1, std::span(d).subspan(0, 1), std::span(l).subspan(0, 1),
               metric);      // warm-up
  HammingSearchStats stats;  // of the first pass
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  int passes = 0;
  do {  // small databases (real codes) take well under a millisecond a pass: repeat for at least 0.1 CPU seconds
    HammingSearchStats pass;
    if (batched) {
      index.search(queries, 1, d, l, metric, {}, &pass);
    } else {
      for (std::size_t q = 0; q < nq; ++q) {
        HammingSearchStats one;
        index.search(std::span(queries).subspan(q * w, w), 1, std::span(d).subspan(q, 1), std::span(l).subspan(q, 1),
                     metric, {}, &one);
        pass.scanned += one.scanned;
        pass.exact += one.exact;
        pass.shifts += one.shifts;
        pass.ladder += one.ladder;
      }
    }
    if (passes++ == 0) stats = pass;
  } while (cpu_seconds() - c0 < 0.1);
  const double s = seconds_since(t0), c = cpu_seconds() - c0;
  const double codes = static_cast<double>(index.ntotal()) * static_cast<double>(nq) * passes;
  const double sectors = index.layout().sectors;
  return {static_cast<double>(stats.exact) / static_cast<double>(std::max<std::int64_t>(stats.scanned, 1)),
          static_cast<double>(stats.shifts) /
              (static_cast<double>(std::max<std::int64_t>(stats.scanned, 1)) * index.layout().sectors),
          codes / s,
          codes * sectors / s,
          codes / c,
          codes * sectors / c,
          1000 * s / (static_cast<double>(nq) * passes),
          static_cast<double>(stats.ladder) / static_cast<double>(std::max<std::int64_t>(stats.scanned, 1))};
}

}  // namespace

int run_garment_bench(const GarmentBenchOptions& o) {
  const GarmentCodeLayout layout;
  const std::size_t words = static_cast<std::size_t>(layout.words());
  Rng rng(1);
  nlohmann::json out;
  out["kernel"] = hamming_kernel_name();
  out["code_bits"] = layout.bits();
  out["cores"] = tbb::info::default_concurrency();
  std::vector<HammingMetric> metrics;  // the scans' metrics (--metric)
  if (o.metric != "weighted") metrics.push_back(HammingMetric::plain);
  if (o.metric != "plain") metrics.push_back(HammingMetric::weighted);
  // Weights tied over the sectors, as learn_hamming_weights makes them (per cell column).
  std::vector<float> weights(words * 64);
  std::uniform_real_distribution<float> u(0.2f, 2.0f);
  for (int j = 0; j < layout.bits_per_sector(); ++j) {
    const float w = u(rng);
    for (int sct = 0; sct < layout.sectors; ++sct)
      weights[static_cast<std::size_t>(sct * layout.words_per_sector() * 64 + j)] = w;
  }

  nlohmann::json scans = nlohmann::json::array();
  for (const int n : {o.small_db, o.large_db}) {
    if (n <= 0) continue;
    for (const char* kind : {"random", "garment-like"}) {
      HammingIndex index(layout);
      std::vector<std::uint64_t> codes, queries;
      if (std::string(kind) == "random") {
        codes = random_codes(static_cast<std::size_t>(n), words, rng);
        queries = random_codes(static_cast<std::size_t>(o.queries), words, rng);
      } else {
        garment_like_codes(layout, static_cast<std::size_t>(n), static_cast<std::size_t>(o.queries), rng, codes,
                           queries);
      }
      std::vector<std::int64_t> ids(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) ids[static_cast<std::size_t>(i)] = i;
      index.add(codes, ids);
      index.set_weights(weights);
      for (const int threads : {1, 0}) {
        std::unique_ptr<tbb::global_control> limit;
        if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, 1);
        for (const HammingMetric m : metrics)
          for (const bool prune : {false, true})
            for (const bool batched : {true, false}) {
              if (!batched && (!prune || threads != 1)) continue;  // one query per call: the pruned one-core rows
              index.set_pruning(prune);
              const ScanFigures f = scan(index, queries, m, batched);
              scans.push_back({{"database", kind},
                               {"database_codes", n},
                               {"database_mb", static_cast<double>(n) * static_cast<double>(words) * 8 / 1e6},
                               {"threads", threads == 1 ? 1 : tbb::info::default_concurrency()},
                               {"metric", m == HammingMetric::plain ? "plain" : "weighted"},
                               {"pruning", prune},
                               {"search", batched ? "batched" : "one query per call"},
                               {"queries_per_call", batched ? o.queries : 1},
                               {"exact_fraction", f.exact_fraction},
                               {"exact_shift_fraction", f.shift_fraction},
                               {"ladder_fraction", f.ladder_fraction},
                               {"codes_per_s", f.codes_per_s},
                               {"code_shifts_per_s", f.code_shifts_per_s},
                               {"codes_per_cpu_s", f.codes_per_cpu_s},
                               {"code_shifts_per_cpu_s", f.code_shifts_per_cpu_s},
                               {"ms_per_query", f.ms_per_query}});
            }
      }
    }
  }
  // Real codes: the union of the given code databases; every 8th code, turned by a random number of sectors, is a
  // query against all the other codes (leave-one-out: its own code is not in the database).
  if (!o.code_indexes.empty()) {
    std::vector<std::uint64_t> all;
    for (const std::string& path : o.code_indexes) {
      const HammingIndex in = HammingIndex::load(path);
      if (!(in.layout() == layout)) throw Error(path + ": not a 16 x 16 x 16 code index");
      all.insert(all.end(), in.codes().begin(), in.codes().end());
    }
    const std::size_t n = all.size() / words;
    HammingIndex index(layout);
    std::vector<std::uint64_t> queries;
    std::uniform_int_distribution<int> shift(0, layout.sectors - 1);
    for (std::size_t i = 0; i < n; ++i) {
      const std::span<const std::uint64_t> c(all.data() + i * words, words);
      if (i % 8 == 0) {
        const GarmentCode turned = rotate_sectors(GarmentCode(c.begin(), c.end()), layout, shift(rng));
        queries.insert(queries.end(), turned.begin(), turned.end());
      } else {
        const std::int64_t id = static_cast<std::int64_t>(i);
        index.add(c, std::span(&id, 1));
      }
    }
    index.set_weights(weights);
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    // Fixed cost of a query (set-up: doubled query, profile, heap, merge): the same queries against one code.
    {
      HammingIndex single(layout);
      const std::int64_t id = 0;
      single.add(std::span(all.data() + words, words), std::span(&id, 1));
      single.set_weights(weights);
      for (const HammingMetric m : metrics) {
        const ScanFigures f = scan(single, queries, m);
        out[m == HammingMetric::plain ? "real_query_overhead_cpu_us_plain" : "real_query_overhead_cpu_us_weighted"] =
            1e6 / f.codes_per_cpu_s;  // one code per query: CPU seconds per query
      }
    }
    for (const HammingMetric m : metrics)
      for (const bool prune : {false, true})
        for (const bool batched : {true, false}) {
          if (!batched && !prune) continue;
          index.set_pruning(prune);
          const ScanFigures f = scan(index, queries, m, batched);
          scans.push_back({{"database", "real codes (leave-one-out)"},
                           {"database_codes", index.ntotal()},
                           {"queries", queries.size() / words},
                           {"threads", 1},
                           {"metric", m == HammingMetric::plain ? "plain" : "weighted"},
                           {"pruning", prune},
                           {"search", batched ? "batched" : "one query per call"},
                           {"queries_per_call", batched ? queries.size() / words : 1},
                           {"exact_fraction", f.exact_fraction},
                           {"exact_shift_fraction", f.shift_fraction},
                           {"ladder_fraction", f.ladder_fraction},
                           {"codes_per_s", f.codes_per_s},
                           {"codes_per_cpu_s", f.codes_per_cpu_s},
                           {"code_shifts_per_cpu_s", f.code_shifts_per_cpu_s},
                           {"ms_per_query", f.ms_per_query}});
        }
  }
  out["scan"] = scans;

  // Feature extraction.
  const TriangleMesh shape = hanging_shape();
  {
    compute_mesh_feature(shape);
    const auto t0 = Clock::now();
    const double c0 = cpu_seconds();
    const int reps = 10;
    for (int i = 0; i < reps; ++i) compute_mesh_feature(shape);
    out["mesh_feature_ms"] = 1000 * seconds_since(t0) / reps;
    out["mesh_feature_cpu_ms"] = 1000 * (cpu_seconds() - c0) / reps;
  }

  if (o.frames > 0) {
    HangingCaptureOptions rig;  // the seed's rig and volume
    rig.frames = o.frames;
    rig.known_rotation = o.known_rotation;
    rig.seed = 7;
    rig.voxels_per_metre = o.voxels_per_metre;  // a 1 × 2 × 2 m volume, as the eval's default
    const int x = std::max(8, static_cast<int>(std::lround(o.voxels_per_metre)));
    rig.volume_dims = Eigen::Vector3i(x, 2 * x, 2 * x);
    const auto t0 = Clock::now();
    const double c0 = cpu_seconds();
    const HangingReconstruction r = reconstruct_hanging_garment(shape, rig);
    const double total = seconds_since(t0), total_cpu = cpu_seconds() - c0;
    // Volume feature: the median wall time and the mean CPU time of feature_reps calls, for the fast path and the
    // plain reference definition, and whether both give the same feature.
    auto time_feature = [&](auto&& fn, double& wall_ms, double& cpu_ms, double& min_ms) {
      GarmentFeature g = fn();  // warm-up
      std::vector<double> walls;
      const double c = cpu_seconds();
      for (int i = 0; i < o.feature_reps; ++i) {
        const auto t = Clock::now();
        g = fn();
        walls.push_back(1000 * seconds_since(t));
      }
      cpu_ms = 1000 * (cpu_seconds() - c) / o.feature_reps;
      std::nth_element(walls.begin(), walls.begin() + walls.size() / 2, walls.end());
      wall_ms = walls[walls.size() / 2];
      min_ms = *std::min_element(walls.begin(), walls.end());
      return g;
    };
    double feature_ms = 0, feature_cpu_ms = 0, feature_min_ms = 0, reference_ms = 0, reference_cpu_ms = 0,
           reference_min_ms = 0, one_ms = 0, one_cpu_ms = 0, one_min_ms = 0;
    auto fast = [&] { return compute_volume_feature(*r.volume, r.world_to_garment); };
    const GarmentFeature f = time_feature(fast, feature_ms, feature_cpu_ms, feature_min_ms);
    {
      const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
      time_feature(fast, one_ms, one_cpu_ms, one_min_ms);
    }
    const GarmentFeature fr =
        time_feature([&] { return compute_volume_feature_reference(*r.volume, r.world_to_garment); }, reference_ms,
                     reference_cpu_ms, reference_min_ms);
    int differing_bits = 0;
    for (std::size_t w = 0; w < f.code.size(); ++w) differing_bits += std::popcount(f.code[w] ^ fr.code[w]);
    const bool same_cylinder = f.axis == fr.axis && f.top == fr.top && f.bottom == fr.bottom && f.radius == fr.radius;
    // Search that code in a database of small_db random codes plus the shape's own direct code.
    HammingIndex index(layout);
    const std::vector<std::uint64_t> codes =
        random_codes(static_cast<std::size_t>(std::max(o.small_db, 1)), words, rng);
    std::vector<std::int64_t> ids(codes.size() / words);
    for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<std::int64_t>(i) + 1;
    index.add(codes, ids);
    const GarmentFeature direct = compute_mesh_feature(shape);
    const std::int64_t zero = 0;
    index.add(direct.code, std::span(&zero, 1));
    float d = 0;
    std::int64_t label = -1;
    const auto t2 = Clock::now();
    index.search(f.code, 1, std::span(&d, 1), std::span(&label, 1));
    const double search_ms = 1000 * seconds_since(t2);
    const auto& vo = r.volume->options();
    out["reconstruction"] = {{"frames", r.frames},
                             {"volume_dims", {vo.dims.x(), vo.dims.y(), vo.dims.z()}},
                             {"voxel_size_m", vo.voxel_size},
                             {"rotation", o.known_rotation ? "known" : "icp"},
                             {"render_seconds", r.render_seconds},
                             {"fuse_seconds", r.fuse_seconds},
                             {"fuse_ms_per_frame", 1000 * r.fuse_seconds / r.frames},
                             {"total_seconds", total},
                             {"volume_feature_ms", feature_ms},
                             {"volume_feature_cpu_ms", feature_cpu_ms},
                             {"volume_feature_min_ms", feature_min_ms},
                             {"volume_feature_one_thread_ms", one_ms},
                             {"volume_feature_one_thread_min_ms", one_min_ms},
                             {"volume_feature_reference_ms", reference_ms},
                             {"volume_feature_reference_min_ms", reference_min_ms},
                             {"volume_feature_reference_cpu_ms", reference_cpu_ms},
                             {"volume_feature_reps", o.feature_reps},
                             {"fast_vs_reference_differing_bits", differing_bits},
                             {"fast_vs_reference_same_cylinder", same_cylinder},
                             {"total_cpu_seconds", total_cpu},
                             {"search_ms", search_ms},
                             {"recognition_ms", feature_ms + search_ms},
                             {"matched_own_direct_code", label == 0},
                             {"distance_to_direct_code", d},
                             {"inside_cells_volume", f.inside_cells},
                             {"inside_cells_direct", direct.inside_cells}};
  }
  if (o.json) {
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << out.dump(1) << "\n";
  }
  return 0;
}

}  // namespace mrf3d::bench

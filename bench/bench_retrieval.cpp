#include "bench_retrieval.h"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include "mrf3d/retrieval/list_category_folders.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "retrieval_common.h"

namespace mrf3d::bench {

namespace {

// FNV-1a over raw bytes.
void hash_bytes(std::uint64_t& h, const void* data, std::size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
}

std::uint64_t hash_features(const SisiFeatures& f) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  auto mat = [&](const auto& m) {
    const auto r = static_cast<std::int64_t>(m.rows()), c = static_cast<std::int64_t>(m.cols());
    hash_bytes(h, &r, sizeof r);
    hash_bytes(h, &c, sizeof c);
    hash_bytes(h, m.data(), static_cast<std::size_t>(m.size()) * sizeof(*m.data()));
  };
  auto vec = [&](const auto& v) {
    const auto n = static_cast<std::int64_t>(v.size());
    hash_bytes(h, &n, sizeof n);
    hash_bytes(h, v.data(), v.size() * sizeof(v[0]));
  };
  mat(f.positions);
  mat(f.normals);
  vec(f.scales);
  vec(f.responses);
  vec(f.levels);
  mat(f.descriptors);
  hash_bytes(h, &f.spacing, sizeof f.spacing);
  hash_bytes(h, &f.samples, sizeof f.samples);
  mat(f.dense_positions);
  vec(f.dense_scales);
  mat(f.dense_descriptors);
  return h;
}

}  // namespace

int run_retrieval_bench(const RetrievalBenchOptions& o) {
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  const RtfIndex index = RtfIndex::load(o.index);
  const SisiOptions sisi = cli::sisi_options_from_metadata(index.metadata(), o.index);
  const auto files = list_category_folders(o.queries, cli::kQueryExtensions, 1);
  nlohmann::json per = nlohmann::json::array();
  double best_sum = 0, mean_sum = 0, cpu_sum = 0;
  std::uint64_t all = 0xcbf29ce484222325ULL;
  for (std::size_t q = 0; q < files.size(); ++q) {
    const MeshOrPointCloud data = read_mesh_or_point_cloud(files[q].path);
    double best = std::numeric_limits<double>::infinity(), total = 0, cpu = 0;
    std::uint64_t h = 0;
    for (int r = 0; r < o.reps; ++r) {
      Rng rng(derive_rng(o.seed, q)());
      const auto t0 = std::chrono::steady_clock::now();
      const std::clock_t c0 = std::clock();
      const SisiFeatures f = data.mesh ? compute_sisi_features(*data.mesh, sisi, rng, files[q].path.string())
                                       : compute_sisi_features(data.cloud, sisi, rng, files[q].path.string());
      const double s = seconds_since(t0);
      cpu += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
      best = std::min(best, s);
      total += s;
      const std::uint64_t hr = hash_features(f);
      if (r > 0 && hr != h)
        throw Error("retrieval bench: features of " + files[q].path.string() + " differ between runs");
      h = hr;
    }
    hash_bytes(all, &h, sizeof h);
    best_sum += best;
    mean_sum += total / o.reps;
    cpu_sum += cpu / o.reps;
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    per.push_back({{"query", files[q].path.filename().string()},
                   {"best_seconds", best},
                   {"mean_seconds", total / o.reps},
                   {"hash", hex}});
  }
  const double Q = static_cast<double>(files.size());
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(all));
  nlohmann::json out{{"queries", files.size()},
                     {"reps", o.reps},
                     {"threads", o.threads},
                     {"mean_best_feature_ms", 1e3 * best_sum / Q},
                     {"mean_feature_ms", 1e3 * mean_sum / Q},
                     {"mean_feature_cpu_ms", 1e3 * cpu_sum / Q},
                     {"features_hash", hex}};
  if (o.json) {
    out["per_query"] = per;
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << out.dump() << "\n";
  }
  return 0;
}

}  // namespace mrf3d::bench

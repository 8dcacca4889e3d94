#pragma once
// Shared by `mrf3d index build`, `mrf3d retrieve` and `mrf3d eval retrieval`: the feature settings, reading a
// query shape (mesh or point cloud) into SISI features, and the search-time options.
#include <CLI/CLI.hpp>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "mrf3d/io/read_mesh_or_point_cloud.h"
#include "mrf3d/retrieval/compute_sisi_features.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d::cli {

// `--pairwise-chance query|model` (RtfIndex::set_pairwise_chance) into `name`, whose value is the default.
inline void add_pairwise_chance_option(CLI::App& sub, std::string& name) {
  sub.add_option("--pairwise-chance", name,
                 "The pairwise term's chance level: query (default: the mean distance of all pairs of the query's own "
                 "matches in each model) or model (the index's per-model scale, before stop 19)")
      ->check(CLI::IsMember({"model", "query"}));
}
inline PairwiseChance pairwise_chance_named(const std::string& name) {
  return name == "model" ? PairwiseChance::model : PairwiseChance::query;
}

// Mesh files a database folder may hold, and query files (meshes or clouds).
inline const std::vector<std::string> kMeshExtensions{".obj", ".ply", ".off", ".stl"};
inline const std::vector<std::string> kQueryExtensions{".obj", ".ply", ".off", ".stl", ".pcd"};

// The SISI settings an index was built with travel in its metadata (JSON) so queries get the same features.
inline std::string sisi_metadata(const SisiOptions& o) {
  return nlohmann::json{{"sisi",
                         {{"spacing", o.spacing},
                          {"samples", o.samples},
                          {"min_samples", o.min_samples},
                          {"max_samples", o.max_samples},
                          {"min_response", o.min_response},
                          {"max_keypoints", o.max_keypoints},
                          {"border_margin", o.border_margin}}}}
      .dump();
}
inline SisiOptions sisi_options_from_metadata(const std::string& text, const std::string& source) {
  SisiOptions o;
  if (text.empty()) return o;
  try {
    const auto j = nlohmann::json::parse(text).at("sisi");
    // Index files written before "spacing" existed used a fixed sample count: their queries keep it.
    o.spacing = j.value("spacing", 0.0);
    o.max_samples = j.value("max_samples", o.max_samples);
    o.min_samples = j.value("min_samples", o.min_samples);
    o.border_margin = j.value("border_margin", 0.0);
    o.samples = j.at("samples").get<int>();
    o.min_response = j.at("min_response").get<double>();
    o.max_keypoints = j.at("max_keypoints").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(source, "metadata", std::string("bad feature settings: ") + e.what());
  }
  return o;
}

// A query read from disk with its features.
struct QueryShape {
  MeshOrPointCloud data;           // the mesh, or the cloud when the file has no triangles
  SisiFeatures features;           // its SISI features
  double feature_seconds = 0;      // time to compute them (wall)
  double feature_cpu_seconds = 0;  // process CPU time meanwhile (all threads; steadier than wall on a busy machine)
};

// Reads a query file and computes its features; every failure is an InputError naming the file.
inline QueryShape read_query_shape(const std::filesystem::path& path, const SisiOptions& options, std::uint64_t seed) {
  QueryShape q;
  q.data = read_mesh_or_point_cloud(path);
  Rng rng(seed);
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  q.features = q.data.mesh ? compute_sisi_features(*q.data.mesh, options, rng, path.string())
                           : compute_sisi_features(q.data.cloud, options, rng, path.string());
  q.feature_seconds = seconds_since(t0);
  q.feature_cpu_seconds = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  return q;
}

}  // namespace mrf3d::cli

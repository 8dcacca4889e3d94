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

// The search-time settings of the pairwise term, shared by `mrf3d retrieve` and `mrf3d eval retrieval`.
struct PairwiseSearchArgs {
  std::string term = "agreement";  // --pairwise: agreement (PairwiseTerm::distance_agreement) or spread (the seed's)
  std::string chance = "query";    // --pairwise-chance (spread only): query or model
  double weight = -1;              // --pairwise-weight κ (agreement; < 0: the library's default)
  int rerank = -1;                 // --rerank: models re-ranked (< 0: the index's; 0 = all)

  void add_options(CLI::App& sub) {
    sub.add_option("--pairwise", term,
                   "The pairwise term: agreement (default: rewards models whose matched points keep the query's "
                   "pairwise distances, all pairs) or spread (the seed's eq. 2.7 over the 8-nearest-keypoint graph)")
        ->check(CLI::IsMember({"agreement", "spread"}));
    sub.add_option("--pairwise-chance", chance,
                   "spread only: the chance level, query (default: the mean distance of all pairs of the query's "
                   "own matches in each model) or model (the index's per-model scale, before stop 19)")
        ->check(CLI::IsMember({"model", "query"}));
    sub.add_option("--pairwise-weight", weight, "agreement only: the term's weight κ (default 4)")
        ->check(CLI::Range(0.0, 1000.0));
    sub.add_option("--rerank", rerank, "Models re-ranked by the pairwise term (default: the index's; 0 = all)")
        ->check(CLI::Range(0, 1000000));
  }
  void apply(RtfIndex& index) const {
    index.set_pairwise_term(term == "spread" ? PairwiseTerm::spread : PairwiseTerm::distance_agreement);
    index.set_pairwise_chance(chance == "model" ? PairwiseChance::model : PairwiseChance::query);
    if (weight >= 0) index.set_agreement_weight(weight);
    if (rerank >= 0) index.set_rerank_candidates(rerank);
  }
  nlohmann::json to_json(const RtfIndex& index) const {
    return {{"term", term},
            {"chance", chance},
            {"weight", index.agreement_weight()},
            {"rerank_candidates", index.options().rerank_candidates}};
  }
};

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

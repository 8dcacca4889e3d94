// mrf3d eval garment: the end-to-end garment pose evaluation of seed §4.5 for one garment mesh. Grasp points,
// the simulated database (or --db), the code index, calibration and test captures with a real domain gap (materials
// not in the database, the held point moved to a random neighbouring vertex, Kinect noise), the learned weighted
// Hamming distance, and the geodesic error on the rest mesh with and without domain adaptation; the Li et al. 2014
// per-frame baseline (nearest rendered depth view per frame, majority vote) on the same frames; with --other-db,
// category classification (seed §4.5.5) over the union of this garment's database and the others'.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <set>

#include "cli_common.h"
#include "cli_parse.h"
#include "eval_garment_calibration_draws.h"
#include "eval_garment_unseen.h"
#include "garment_cli_common.h"
#include "mrf3d/garment/build_garment_database.h"
#include "mrf3d/garment/cell_mismatch_rates.h"
#include "mrf3d/garment/compute_depth_view_descriptor.h"
#include "mrf3d/garment/compute_garment_feature.h"
#include "mrf3d/garment/compute_geodesic_distances.h"
#include "mrf3d/garment/compute_grasp_points.h"
#include "mrf3d/garment/depth_view_index.h"
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/garment/learn_hamming_weights.h"
#include "mrf3d/garment/read_garment_mesh.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/garment/render_depth_view_descriptors.h"
#include "mrf3d/garment/simulate_hanging_garment.h"
#include "mrf3d/garment/vote_frame_labels.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/seconds_since.h"
#include "mrf3d/util/write_line_plot.h"

namespace mrf3d::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string mesh, category, out, db, garment, materials = "default", volume_dims, other_db;
  std::string db_codes = "capture", code_cache;  // how database codes are made; where they are kept between runs
  std::vector<double> svm_c_grid;                // weight learning: C grid of every cross-validated variant
  std::vector<std::string> da_variants;          // weight learning: the variants to run (first = reported)
  int db_frames = 30;                            // frames of a database entry's virtual capture
  bool db_noise = false;                         // Kinect noise in the database's virtual captures too
  double scale = 1.0, spacing = 0.05, settle_speed = 0.01, voxels_per_metre = 384, offset_probability = 1.0;
  int limit_grasps = 0, test_poses = 0, calibration_poses = 5, frames = 300, max_sim_vertices = 3000;
  int max_steps = 20000, views = 36;
  int calibration_draws = 0;  // --calibration-draws: repeated calibration splits of the same captures (0 = off)
  bool known_rotation = false, no_baseline = false;
  UnseenGarmentOptions unseen;  // --unseen: garments not in the database (seed §4.5.4)
};

// One capture of the evaluation (calibration or test), with the domain gap applied.
struct GapCapture {
  int grasp_index = -1;           // nominal grasp point (database pose)
  int held_rest_vertex = -1;      // rest-mesh vertex actually held (offset to a neighbour)
  int held_sim_vertex = -1;       // the same on the simulation mesh
  GarmentMaterial material;       // the gap material (not in the database)
  bool calibration = false;       // calibration (weights) or test
  TriangleMesh hanging;           // settled state, garment frame
  GarmentCode code;               // its code from the reconstruction
  double reconstruct_s = 0;       // fusion time
  double feature_ms = 0;          // feature extraction time
  int li_vertex = -1;             // Li et al. 2014: predicted rest vertex (test captures; -1 without the baseline)
  double li_s = 0;                // its time for the whole capture: descriptors of every frame, search, vote
  double li_vote_fraction = 0;    // frames that voted for the winning grasp point / frames that voted
  std::string li_category;        // --other-db: the Li vote's category
  std::string category_plain;     // --other-db: nearest code's category, plain Hamming
  std::string category_weighted;  // --other-db: the same, weighted Hamming
};

// One database as the category classification sees it: its codes and rendered views.
struct CategoryDatabase {
  std::string path;                // folder
  std::string garment, category;   // its garment and category
  std::vector<GarmentCode> codes;  // one per entry
  std::vector<float> views;        // entries × views × descriptor dim (empty without the baseline)
};

// Vertex neighbours of a triangle mesh (edge adjacency), sorted and unique.
std::vector<std::vector<int>> vertex_neighbours(const TriangleMesh& mesh) {
  std::vector<std::vector<int>> nb(static_cast<std::size_t>(mesh.num_vertices()));
  const Triangles3i& t = mesh.triangles();
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = t(f, k), b = t(f, (k + 1) % 3);
      nb[static_cast<std::size_t>(a)].push_back(b);
      nb[static_cast<std::size_t>(b)].push_back(a);
    }
  for (auto& v : nb) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  }
  return nb;
}

// Geodesic error of predicting rest vertex `vertex` when `held` was held (`dist`: geodesic distances from `held`);
// on another connected part, the straight line.
double grasp_error(const std::vector<double>& dist, const TriangleMesh& rest, int vertex, int held) {
  const double err = dist[static_cast<std::size_t>(vertex)];
  if (std::isfinite(err)) return err;
  return static_cast<double>((rest.vertices().row(vertex) - rest.vertices().row(held)).norm());
}

void write_text(const fs::path& path, const std::string& text) {
  write_file_atomically(path, [&](const fs::path& tmp) {
    std::ofstream f(tmp);
    f << text;
    f.close();
    if (!f) throw Error(path.string() + ": write failed");
  });
}

// The codes of every entry of `db`: the direct inside test on the mesh, or (db_codes = capture) through a (by default
// noise-free) virtual capture of the rig with the turntable's known rotation and db_frames frames, fused into the same
// TSDF as the test captures (the simulated-to-reconstructed gap then holds only the material, the grasp offset, the
// sensor noise and the rotation compensation). With a code cache folder the codes are kept in a HammingIndex file
// named by the garment and a hash of what made them, and reused when that file's metadata matches.
std::vector<GarmentCode> database_codes(const GarmentDatabase& db, const fs::path& db_path, const Args& a,
                                        const HangingCaptureOptions& rig, const GarmentFeatureOptions& fo,
                                        std::uint64_t seed) {
  HangingCaptureOptions vr = rig;
  vr.frames = a.db_frames;
  vr.noise = a.db_noise;
  vr.known_rotation = true;
  const bool capture = a.db_codes == "capture";
  const nlohmann::json key{{"database", fs::weakly_canonical(db_path).string()},
                           {"garment", db.garment()},
                           {"entries", db.size()},
                           {"codes", a.db_codes},
                           {"rig", capture ? hanging_capture_to_json(vr) : nlohmann::json()},
                           {"inside_rays", fo.inside_rays},
                           {"seed", seed}};
  const std::string meta = key.dump();
  fs::path cache;
  if (!a.code_cache.empty()) {
    cache = fs::path(a.code_cache) / (db.garment() + "-" + std::to_string(std::hash<std::string>{}(meta)) + ".idx");
    if (fs::exists(cache)) {
      const HammingIndex cached = naming_input(cache.string(), [&] { return HammingIndex::load(cache); });
      if (cached.metadata == meta && cached.ntotal() == static_cast<std::int64_t>(db.size())) {
        std::vector<GarmentCode> codes(db.size());
        const std::size_t w = static_cast<std::size_t>(cached.words());
        for (std::size_t e = 0; e < db.size(); ++e)
          codes[e].assign(cached.codes().begin() + static_cast<std::ptrdiff_t>(e * w),
                          cached.codes().begin() + static_cast<std::ptrdiff_t>((e + 1) * w));
        return codes;
      }
    }
  }
  std::vector<GarmentCode> codes(db.size());
  ProgressBar bar("index " + db.garment(), db.size());
  tbb::parallel_for(std::size_t{0}, db.size(), std::size_t{1}, [&](std::size_t e) {
    const TriangleMesh& mesh = db.entries()[e].hanging_mesh;
    if (capture) {
      HangingCaptureOptions r = vr;
      r.seed = derive_rng(seed, 300000 + e)();
      const HangingReconstruction rec = reconstruct_hanging_garment(mesh, r);
      codes[e] = compute_volume_feature(*rec.volume, rec.world_to_garment, fo).code;
    } else {
      codes[e] = compute_mesh_feature(mesh, fo).code;
    }
    bar.advance();
  });
  if (!cache.empty()) {
    HammingIndex out(fo.layout);
    for (std::size_t e = 0; e < db.size(); ++e) {
      const std::int64_t id = static_cast<std::int64_t>(e);
      out.add(codes[e], std::span(&id, 1));
    }
    out.metadata = meta;
    fs::create_directories(cache.parent_path());
    out.save(cache);
  }
  return codes;
}

// A fingerprint of a database's content (every entry's grasp vertex, material and settled vertices), so that a
// database regenerated at the same path does not hit a stale capture cache.
std::string database_fingerprint(const GarmentDatabase& db) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over the hashes of the parts
  auto mix = [&h](std::uint64_t v) { h = (h ^ v) * 1099511628211ull; };
  for (const GarmentDatabaseEntry& e : db.entries()) {
    mix(static_cast<std::uint64_t>(e.grasp_vertex));
    mix(std::hash<std::string>{}(e.material.name));
    const Points3f& v = e.hanging_mesh.vertices();
    mix(std::hash<std::string_view>{}(
        std::string_view(reinterpret_cast<const char*>(v.data()), static_cast<std::size_t>(v.size()) * sizeof(float))));
  }
  return std::to_string(h);
}

// Bump when the simulation, capture, fusion or feature code changes what a capture's code is.
constexpr int kCaptureCacheVersion = 1;

// The capture cache (--code-cache): the calibration and test captures' codes, held vertices, times and baseline
// votes in a JSON file named by the garment and a hash of everything that made them (`meta`); reused when the
// file's metadata equals `meta` and its planned captures (pose, held vertex) equal `caps`'. Returns false on a miss.
bool read_capture_cache(const nlohmann::json& j, const std::string& meta, std::vector<GapCapture>& caps, int words) {
  if (j.value("metadata", std::string()) != meta || !j.contains("captures") || j["captures"].size() != caps.size())
    return false;
  std::vector<GapCapture> loaded = caps;
  for (std::size_t i = 0; i < caps.size(); ++i) {
    const nlohmann::json& c = j["captures"][i];
    GapCapture& g = loaded[i];
    if (c.at("grasp_index").get<int>() != g.grasp_index || c.at("held_rest_vertex").get<int>() != g.held_rest_vertex ||
        c.at("code").size() != static_cast<std::size_t>(words))
      return false;
    g.code = c.at("code").get<std::vector<std::uint64_t>>();
    g.reconstruct_s = c.at("reconstruct_s").get<double>();
    g.feature_ms = c.at("feature_ms").get<double>();
    g.li_vertex = c.at("li_vertex").get<int>();
    g.li_s = c.at("li_s").get<double>();
    g.li_vote_fraction = c.at("li_vote_fraction").get<double>();
    g.li_category = c.at("li_category").get<std::string>();
  }
  caps = std::move(loaded);
  return true;
}

bool load_capture_cache(const fs::path& file, const std::string& meta, std::vector<GapCapture>& caps, int words) {
  if (!fs::exists(file)) return false;
  try {
    std::ifstream f(file);
    const nlohmann::json j = nlohmann::json::parse(f);
    return read_capture_cache(j, meta, caps, words);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file.string(), "", std::string("not a capture cache: ") + e.what());
  }
}

void save_capture_cache(const fs::path& file, const std::string& meta, const std::vector<GapCapture>& caps) {
  nlohmann::json list = nlohmann::json::array();
  for (const GapCapture& c : caps)
    list.push_back({{"grasp_index", c.grasp_index},
                    {"held_rest_vertex", c.held_rest_vertex},
                    {"calibration", c.calibration},
                    {"material", c.material.name},
                    {"code", c.code},
                    {"reconstruct_s", c.reconstruct_s},
                    {"feature_ms", c.feature_ms},
                    {"li_vertex", c.li_vertex},
                    {"li_s", c.li_s},
                    {"li_vote_fraction", c.li_vote_fraction},
                    {"li_category", c.li_category}});
  fs::create_directories(file.parent_path());
  write_text(file, nlohmann::json{{"metadata", meta}, {"captures", list}}.dump() + "\n");
}

// Cell mismatch rates (cell_mismatch_rates) as JSON: overall, per layer and per ring (means over the cells).
nlohmann::json cell_mismatch_json(const CellMismatchRates& r, const GarmentCodeLayout& l) {
  auto mean = [&](const std::vector<double>& v, int layer, int ring) {
    double sum = 0;
    int n = 0;
    for (int y = 0; y < l.layers; ++y)
      for (int x = 0; x < l.rings; ++x)
        if ((layer < 0 || y == layer) && (ring < 0 || x == ring)) {
          sum += v[static_cast<std::size_t>(y * l.rings + x)];
          ++n;
        }
    return n ? sum / n : 0.0;
  };
  nlohmann::json by_layer = nlohmann::json::array(), by_ring = nlohmann::json::array();
  for (int y = 0; y < l.layers; ++y) by_layer.push_back({{"own", mean(r.own, y, -1)}, {"other", mean(r.other, y, -1)}});
  for (int x = 0; x < l.rings; ++x) by_ring.push_back({{"own", mean(r.own, -1, x)}, {"other", mean(r.other, -1, x)}});
  return {{"own", mean(r.own, -1, -1)},   {"other", mean(r.other, -1, -1)}, {"own_pairs", r.own_pairs},
          {"other_pairs", r.other_pairs}, {"by_layer", by_layer},           {"by_ring", by_ring}};
}

std::vector<DomainAdaptationVariant> domain_adaptation_variants(const Args& a) {
  std::vector<DomainAdaptationVariant> variants;
  {
    // The previous default (stops 16–19): near poses (≤ 5 cm geodesic) are right answers, towards uniform; the tying
    // (layer, ring, layer + ring, (layer, ring)) and C chosen together by cross-validation over the calibration
    // captures, scored by the held-out capture's geodesic error; unit weights unless that error improves on theirs.
    const std::vector<WeightTying> tyings{WeightTying::layer, WeightTying::ring, WeightTying::layer_ring,
                                          WeightTying::cell_column};
    LearnWeightsOptions geo;
    geo.relevant_radius = 0.05;
    geo.tying_grid = tyings;
    geo.criterion = CvCriterion::geodesic;
    variants.push_back({"cv-geodesic-tyings-near5cm", geo, true});
    // The default before that: near poses (≤ 5 cm geodesic) are right answers, towards uniform, C by
    // cross-validation, unit weights unless the cross-validation improves on them, one weight per (layer, ring).
    LearnWeightsOptions o;
    o.relevant_radius = 0.05;
    variants.push_back({"cv-uniform-cell-near5cm", o, true});
    LearnWeightsOptions exact = o;  // only the exact pose is a right answer
    exact.relevant_radius = 0;
    variants.push_back({"cv-uniform-cell", exact, false});
    LearnWeightsOptions seed = exact;
    seed.c_grid.clear();
    seed.C = 10;
    seed.toward_uniform = false;
    variants.push_back({"seed-C10-cell", seed, false});
    auto tied = [](LearnWeightsOptions t, WeightTying tying) {
      t.tying = tying;
      return t;
    };
    variants.push_back({"cv-uniform-layer", tied(exact, WeightTying::layer), false});
    variants.push_back({"cv-uniform-ring", tied(exact, WeightTying::ring), false});
    LearnWeightsOptions ungated = o;  // the previous default without the fallback to unit weights
    ungated.keep_unit_unless_better = false;
    variants.push_back({"cv-uniform-cell-near5cm-ungated", ungated, true});
    LearnWeightsOptions geo_graded = geo;  // graded pairs: entries within 10 cm against those ≥ 5 cm farther
    geo_graded.relevant_radius = 0.10;
    geo_graded.graded_margin = 0.05;
    variants.push_back({"cv-geodesic-tyings-graded", geo_graded, true});
    // The database's own materials as training queries too (LearnWeightsOptions::database_queries).
    auto with_database = [](LearnWeightsOptions t) {
      t.database_queries = true;
      return t;
    };
    variants.push_back({"db-cv-geodesic-tyings-near5cm", with_database(geo), true});
    const LearnWeightsOptions db_exact = with_database(exact);
    variants.push_back({"db-cv-uniform-cell", db_exact, false});
    variants.push_back({"db-cv-uniform-ring", tied(db_exact, WeightTying::ring), false});
    variants.push_back({"db-cv-uniform-layer-ring", tied(db_exact, WeightTying::layer_ring), false});
  }
  // Default (stop 20): db-cv-uniform-cell — the calibration captures plus the database's own entries as training
  // queries, exact pose, towards uniform, C by cross-validation over the captures, one weight per (layer, ring).
  // Chosen over --calibration-draws 12 on every pose of the sweater and shorts (the best mean of the variants on
  // both), then confirmed on the jeans, held out (11 of 12 draws better than unit weights, none worse).
  const auto chosen = std::find_if(variants.begin(), variants.end(),
                                   [](const DomainAdaptationVariant& v) { return v.name == "db-cv-uniform-cell"; });
  std::rotate(variants.begin(), chosen, chosen + 1);  // to the front, the others in their order
  if (!a.svm_c_grid.empty()) {
    for (const double c : a.svm_c_grid)
      if (!(c > 0)) throw UsageError("--svm-c-grid: every C must be positive, got " + std::to_string(c));
    for (DomainAdaptationVariant& v : variants)
      if (!v.options.c_grid.empty()) v.options.c_grid = a.svm_c_grid;
  }
  if (!a.da_variants.empty()) {  // keep the named variants in the given order (the first is reported as weighted)
    std::vector<DomainAdaptationVariant> kept;
    for (const std::string& name : a.da_variants) {
      if (name.empty()) continue;
      const auto it = std::find_if(variants.begin(), variants.end(),
                                   [&](const DomainAdaptationVariant& v) { return v.name == name; });
      if (it == variants.end()) throw UsageError("--da-variants: unknown variant '" + name + "'");
      kept.push_back(*it);
    }
    if (kept.empty()) throw UsageError("--da-variants: no variant given");
    variants = std::move(kept);
  }
  return variants;
}

// The smallest and largest weight over the code's meaningful bits.
std::pair<float, float> weight_range(const LearnedWeights& w, const GarmentCodeLayout& l) {
  std::pair<float, float> r{std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
  for (int s = 0; s < l.sectors; ++s)
    for (int layer = 0; layer < l.layers; ++layer)
      for (int ring = 0; ring < l.rings; ++ring) {
        const float v = w.weights[l.weight_index(layer, ring, s)];
        r = {std::min(r.first, v), std::max(r.second, v)};
      }
  return r;
}

// Every (tying, C) the cross-validation tried and its held-out rank / geodesic error.
nlohmann::json cv_settings_json(const LearnedWeights& w) {
  nlohmann::json list = nlohmann::json::array();
  for (const CvSetting& c : w.cv_settings)
    list.push_back({{"tying", weight_tying_name(c.tying)}, {"C", c.C}, {"rank", c.rank}, {"error_m", c.error}});
  return list;
}

int run_eval(const Args& a, const CommonOptions& common) {
  // Inputs first: a bad mesh or option fails before anything is written.
  HangingCaptureOptions rig;
  rig.frames = a.frames;
  rig.voxels_per_metre = a.voxels_per_metre;
  rig.known_rotation = a.known_rotation;
  if (!a.volume_dims.empty()) {
    const std::vector<double> d = parse_numbers(a.volume_dims, 3, "--volume-dims");
    rig.volume_dims = Eigen::Vector3i(static_cast<int>(d[0]), static_cast<int>(d[1]), static_cast<int>(d[2]));
  } else {
    // The seed's volume (1 m × 2 m × 2 m) at the chosen resolution.
    const int x = std::max(8, static_cast<int>(std::lround(1.0 * a.voxels_per_metre)));
    rig.volume_dims = Eigen::Vector3i(x, 2 * x, 2 * x);
  }
  plan_hanging_capture(rig);  // validates the rig
  const std::vector<DomainAdaptationVariant> variants =
      domain_adaptation_variants(a);  // validates --svm-c-grid, --da-variants
  const std::vector<GarmentMaterial> materials = parse_garment_materials(a.materials);
  const fs::path out(a.out);
  // --other-db is read now, so that a bad database fails before anything is simulated or written.
  std::vector<std::pair<std::string, GarmentDatabase>> other_dbs;
  for (std::size_t at = 0; at < a.other_db.size();) {
    const std::size_t comma = std::min(a.other_db.find(',', at), a.other_db.size());
    const std::string path = a.other_db.substr(at, comma - at);
    at = comma + 1;
    if (path.empty()) continue;
    GarmentDatabase o = naming_input(path, [&] { return GarmentDatabase::load(path); });
    if (o.size() == 0) throw InputError(path, "", "the database has no entry");
    other_dbs.emplace_back(path, std::move(o));
  }
  if (!a.other_db.empty() && other_dbs.empty()) throw UsageError("--other-db: no database given");
  for (const std::string& m : a.unseen.meshes) {  // --unseen meshes too
    GarmentMeshOptions mo;
    mo.scale = a.unseen.scale;
    naming_input(m, [&] { return read_garment_mesh(m, mo); });
  }

  const auto t_total = Clock::now();
  GarmentDatabase db;
  int uv_points = 0;
  if (!a.db.empty()) {
    db = naming_input(a.db, [&] { return GarmentDatabase::load(a.db); });
    if (db.size() == 0) throw InputError(a.db, "", "the database has no entry");
  } else {
    GarmentMeshOptions mo;
    mo.scale = a.scale;
    const GarmentMesh garment = read_garment_mesh(a.mesh, mo);
    GraspPointOptions go;
    go.spacing = a.spacing;
    go.seed = common.seed;
    GraspPointResult grasp = naming_input(a.mesh, [&] { return compute_grasp_points(garment, go); });
    uv_points = static_cast<int>(grasp.points.size());
    // --limit-grasps: an even stride through the list (keeps the spread over the garment).
    if (a.limit_grasps > 0 && static_cast<int>(grasp.points.size()) > a.limit_grasps) {
      std::vector<GraspPoint> kept;
      const double step = static_cast<double>(grasp.points.size()) / a.limit_grasps;
      for (int i = 0; i < a.limit_grasps; ++i)
        kept.push_back(grasp.points[static_cast<std::size_t>(std::floor(i * step))]);
      grasp.points = std::move(kept);
    }
    GarmentDatabaseOptions o;
    o.garment = a.garment.empty() ? fs::path(a.mesh).stem().string() : a.garment;
    o.category = a.category;
    o.materials = materials;
    o.max_sim_vertices = a.max_sim_vertices;
    o.simulation.max_steps = a.max_steps;
    o.simulation.settle_speed = a.settle_speed;
    o.simulation.seed = common.seed;
    GarmentDatabaseReport rep;
    {
      ProgressBar bar("simulate database", grasp.points.size() * materials.size());
      rep = build_garment_database(garment.mesh, grasp.points, o, out / "db", [&] { bar.advance(); });
    }
    if (rep.failed > 0) {
      std::string msg = (out / "db").string() + ": " + std::to_string(rep.failed) + " entries did not settle:";
      for (const std::string& f : rep.failures) msg += "\n  " + f;
      throw Error(msg);
    }
    db = GarmentDatabase::load(out / "db");
  }
  const double db_seconds = seconds_since(t_total);

  // Database materials (the gap materials are drawn between them) and poses present.
  std::vector<GarmentMaterial> db_materials;
  std::set<std::string> names;
  std::set<int> poses_present;
  for (const GarmentDatabaseEntry& e : db.entries()) {
    if (names.insert(e.material.name).second) db_materials.push_back(e.material);
    poses_present.insert(e.grasp_index);
  }
  const std::vector<int> poses(poses_present.begin(), poses_present.end());
  if (poses.size() < 3)
    throw InputError(a.db.empty() ? (out / "db").string() : a.db, "",
                     "needs at least 3 grasp points (calibration + test), has " + std::to_string(poses.size()));

  // The code index (direct inside test on the database meshes).
  const GarmentFeatureOptions fo;
  HammingIndex index(fo.layout);
  std::vector<std::int64_t> db_labels;
  const double t_codes = seconds_since(t_total);
  const std::vector<GarmentCode> codes =
      database_codes(db, a.db.empty() ? out / "db" : fs::path(a.db), a, rig, fo, common.seed);
  const double db_code_seconds = seconds_since(t_total) - t_codes;
  {
    for (std::size_t e = 0; e < db.size(); ++e) {
      const std::int64_t id = static_cast<std::int64_t>(e);
      index.add(codes[e], std::span(&id, 1));
      db_labels.push_back(db.entries()[e].grasp_index);
    }
  }

  // Li et al. 2014: every entry rendered from --views turntable angles by the rig's camera (id = entry).
  const bool li = !a.no_baseline;
  const DepthViewDescriptorOptions dvo;
  const int dv_dim = depth_view_descriptor_size(dvo);
  DepthViewIndex views(dv_dim);
  double li_db_seconds = 0;
  auto render_views = [&](const GarmentDatabase& d, const std::string& what) {
    std::vector<std::vector<float>> per(d.size());
    ProgressBar bar(what, d.size());
    tbb::parallel_for(std::size_t{0}, d.size(), std::size_t{1}, [&](std::size_t e) {
      per[e] = render_depth_view_descriptors(d.entries()[e].hanging_mesh, rig, a.views, dvo);
      bar.advance();
    });
    std::vector<float> all;
    all.reserve(d.size() * static_cast<std::size_t>(a.views * dv_dim));
    for (const auto& p : per) all.insert(all.end(), p.begin(), p.end());
    return all;
  };
  if (li) {
    const auto t0 = Clock::now();
    const std::vector<float> all = render_views(db, "render views");
    std::vector<std::int64_t> ids;
    for (std::size_t e = 0; e < db.size(); ++e) ids.insert(ids.end(), static_cast<std::size_t>(a.views), e);
    views.add(all, ids);
    li_db_seconds = seconds_since(t0);
  }

  // --other-db: the other garments' databases (codes and views made the same way), for category classification.
  std::vector<CategoryDatabase> others;
  for (const auto& [path, o] : other_dbs) {
    CategoryDatabase c{path, o.garment(), o.category(), database_codes(o, path, a, rig, fo, common.seed), {}};
    if (li) c.views = naming_input(path, [&, &o = o] { return render_views(o, "render views " + o.garment()); });
    others.push_back(std::move(c));
  }
  // The union index: this database's entries first (id = entry), then the others'; categories by id.
  const bool classify = !others.empty();
  std::vector<std::string> category_names{db.category()};
  std::vector<std::int64_t> category_of;  // union id → index into category_names
  HammingIndex union_index(fo.layout);
  DepthViewIndex union_views(dv_dim);
  if (classify) {
    auto category_index = [&](const std::string& c) {
      const auto it = std::find(category_names.begin(), category_names.end(), c);
      if (it != category_names.end()) return static_cast<std::int64_t>(it - category_names.begin());
      category_names.push_back(c);
      return static_cast<std::int64_t>(category_names.size() - 1);
    };
    auto add_all = [&](const std::vector<GarmentCode>& cs, const std::vector<float>& vs, const std::string& cat) {
      const std::int64_t ci = category_index(cat);
      for (std::size_t e = 0; e < cs.size(); ++e) {
        const std::int64_t id = static_cast<std::int64_t>(category_of.size());
        union_index.add(cs[e], std::span(&id, 1));
        category_of.push_back(ci);
        if (li) {
          const std::vector<std::int64_t> ids(static_cast<std::size_t>(a.views), id);
          union_views.add(std::span(vs).subspan(e * static_cast<std::size_t>(a.views * dv_dim),
                                                static_cast<std::size_t>(a.views * dv_dim)),
                          ids);
        }
      }
    };
    add_all(codes, views.descriptors(), db.category());
    for (const CategoryDatabase& c : others) add_all(c.codes, c.views, c.category);
  }

  // Calibration and test poses: a seeded permutation of the database poses, disjoint.
  Rng rng = derive_rng(common.seed, 0);
  std::vector<int> order = poses;
  std::shuffle(order.begin(), order.end(), rng);
  const int n_cal = std::min<int>(a.calibration_poses, static_cast<int>(order.size()) - 1);
  int n_test = static_cast<int>(order.size()) - n_cal;
  if (a.test_poses > 0) n_test = std::min(n_test, a.test_poses);

  // Simulation mesh and grasp vertices on it.
  const bool coarse = db.sim_rest_mesh().num_vertices() > 0;
  const TriangleMesh& sim_mesh = coarse ? db.sim_rest_mesh() : db.rest_mesh();
  const std::vector<std::vector<int>> nb = vertex_neighbours(sim_mesh);
  const KdTree3f sim_tree(sim_mesh.vertices());

  std::vector<GapCapture> caps;
  for (int i = 0; i < n_cal + n_test; ++i) {
    GapCapture c;
    c.calibration = i < n_cal;
    c.grasp_index = order[static_cast<std::size_t>(i)];
    Rng r = derive_rng(common.seed, 1 + static_cast<std::uint64_t>(i));
    c.material = gap_material(db_materials, r, i);
    const GraspPoint& g = db.grasp_points()[static_cast<std::size_t>(c.grasp_index)];
    int v = sim_tree.nearest(g.position).first;
    const auto& n = nb[static_cast<std::size_t>(v)];
    if (!n.empty() && std::bernoulli_distribution(a.offset_probability)(r))
      v = n[std::uniform_int_distribution<std::size_t>(0, n.size() - 1)(r)];
    c.held_sim_vertex = v;
    c.held_rest_vertex = coarse ? db.sim_to_rest()[static_cast<std::size_t>(v)] : v;
    caps.push_back(std::move(c));
  }

  // --code-cache: the captures of an earlier run with the same settings (everything that shapes them is in the key).
  fs::path capture_cache;
  std::string capture_meta;
  bool captures_cached = false;
  if (!a.code_cache.empty()) {
    nlohmann::json other = nlohmann::json::array();
    for (const auto& [path, o] : other_dbs) other.push_back({fs::weakly_canonical(path).string(), o.size()});
    const nlohmann::json key{{"version", kCaptureCacheVersion},
                             {"database", fs::weakly_canonical(a.db.empty() ? out / "db" : fs::path(a.db)).string()},
                             {"garment", db.garment()},
                             {"entries", db.size()},
                             {"fingerprint", database_fingerprint(db)},
                             {"rig", hanging_capture_to_json(rig)},
                             {"known_rotation", rig.known_rotation},
                             {"settle_speed", a.settle_speed},
                             {"max_steps", a.max_steps},
                             {"offset_probability", a.offset_probability},
                             {"calibration", n_cal},
                             {"test", n_test},
                             {"inside_rays", fo.inside_rays},
                             {"layout", {fo.layout.layers, fo.layout.rings, fo.layout.sectors}},
                             {"baseline", li ? a.views : 0},
                             {"other_db", li ? other : nlohmann::json::array()},
                             {"seed", common.seed}};
    capture_meta = key.dump();
    capture_cache = fs::path(a.code_cache) /
                    (db.garment() + "-captures-" + std::to_string(std::hash<std::string>{}(capture_meta)) + ".json");
    captures_cached = load_capture_cache(capture_cache, capture_meta, caps, fo.layout.words());
  }

  // Simulate the gap captures' hanging states (parallel, one Bullet world each).
  if (!captures_cached) {
    ProgressBar bar("simulate captures", caps.size());
    std::vector<std::string> failures(caps.size());
    tbb::parallel_for(std::size_t{0}, caps.size(), std::size_t{1}, [&](std::size_t i) {
      HangingSimulationOptions so;
      so.max_steps = a.max_steps;
      so.settle_speed = a.settle_speed;
      so.seed = derive_rng(common.seed, 100000 + i)();
      try {
        caps[i].hanging = simulate_hanging_garment(sim_mesh, caps[i].held_sim_vertex, caps[i].material, so).mesh;
      } catch (const Error& e) {
        failures[i] = e.what();
      }
      bar.advance();
    });
    for (std::size_t i = 0; i < caps.size(); ++i)
      if (!failures[i].empty())
        throw Error("gap capture " + std::to_string(i) + " (grasp " + std::to_string(caps[i].grasp_index) +
                    ", material " + caps[i].material.name + "): " + failures[i]);
  }

  // Capture (ray casting + Kinect noise) and reconstruct each, then the code. Sequential: the fusion itself is
  // parallel, and the times are those of one garment at a time.
  // The Li et al. 2014 baseline sees the same frames (test captures): one descriptor per frame as it is rendered,
  // then every frame's nearest rendered view and the majority vote over the frames' grasp points.
  const CameraBox box = plan_hanging_capture(rig).segmentation_box;
  if (!captures_cached) {
    ProgressBar bar("reconstruct captures", caps.size());
    std::vector<float> frame_desc(static_cast<std::size_t>(rig.frames) * static_cast<std::size_t>(dv_dim));
    std::vector<std::int64_t> seen(static_cast<std::size_t>(rig.frames));
    for (std::size_t i = 0; i < caps.size(); ++i) {
      HangingCaptureOptions r = rig;
      r.seed = derive_rng(common.seed, 200000 + i)();
      const bool baseline = li && !caps[i].calibration;
      HangingFrameObserver observer;
      if (baseline) {
        std::fill(seen.begin(), seen.end(), 0);
        observer = [&](int f, const DepthImage& depth) {
          const std::size_t fs = static_cast<std::size_t>(f);
          seen[fs] = compute_depth_view_descriptor(
              depth, r.intrinsic, box, dvo,
              std::span(frame_desc).subspan(fs * static_cast<std::size_t>(dv_dim), static_cast<std::size_t>(dv_dim)));
        };
      }
      const HangingReconstruction rec = reconstruct_hanging_garment(caps[i].hanging, r, {}, observer);
      caps[i].reconstruct_s = rec.fuse_seconds;
      const auto t0 = Clock::now();
      caps[i].code = compute_volume_feature(*rec.volume, rec.world_to_garment, fo).code;
      caps[i].feature_ms = 1000 * seconds_since(t0);
      if (baseline) {
        const auto t1 = Clock::now();
        std::vector<float> d(seen.size());
        std::vector<std::int64_t> l(seen.size());
        views.search(frame_desc, 1, d, l);
        for (std::size_t f = 0; f < l.size(); ++f)
          l[f] = seen[f] && l[f] >= 0 ? db.entries()[static_cast<std::size_t>(l[f])].grasp_index : -1;
        const FrameVote vote = vote_frame_labels(l, d);
        caps[i].li_s = rec.observer_seconds + seconds_since(t1);
        if (vote.label < 0)
          throw Error("gap capture " + std::to_string(i) + ": no frame shows the garment inside the rig's box");
        caps[i].li_vertex = db.grasp_points()[static_cast<std::size_t>(vote.label)].vertex;
        caps[i].li_vote_fraction = static_cast<double>(vote.votes) / vote.voters;
        if (classify) {
          union_views.search(frame_desc, 1, d, l);
          for (std::size_t f = 0; f < l.size(); ++f)
            l[f] = seen[f] && l[f] >= 0 ? category_of[static_cast<std::size_t>(l[f])] : -1;
          caps[i].li_category = category_names[static_cast<std::size_t>(vote_frame_labels(l, d).label)];
        }
      }
      bar.advance();
    }
  }

  if (!capture_cache.empty() && !captures_cached) save_capture_cache(capture_cache, capture_meta, caps);

  // Domain adaptation from the calibration captures.
  std::vector<std::uint64_t> cal_codes;
  std::vector<std::int64_t> cal_labels;
  for (const GapCapture& c : caps)
    if (c.calibration) {
      cal_codes.insert(cal_codes.end(), c.code.begin(), c.code.end());
      cal_labels.push_back(c.grasp_index);
    }
  const GeodesicDistances geodesics(db.rest_mesh());
  // Geodesic distances from each capture's held point (computed once: the weight learning, every method and variant
  // and the calibration draws use them).
  std::vector<std::vector<double>> held_dist(caps.size());
  for (std::size_t i = 0; i < caps.size(); ++i) held_dist[i] = geodesics.from(caps[i].held_rest_vertex);
  // Capture i's geodesic distance to every entry's grasp vertex, appended to `out` (1e3 where unreachable): what the
  // variants that count near poses as right answers learn from.
  auto append_pose_distances = [&](std::size_t i, std::vector<float>& out) {
    for (const GarmentDatabaseEntry& e : db.entries()) {
      const double d = held_dist[i][static_cast<std::size_t>(e.grasp_vertex)];
      out.push_back(std::isfinite(d) ? static_cast<float>(d) : 1e3f);
    }
  };
  std::vector<float> cal_pose_distances;
  for (std::size_t i = 0; i < caps.size(); ++i)
    if (caps[i].calibration) append_pose_distances(i, cal_pose_distances);
  // The variants are independent (each its own cross-validation on one thread): learned in parallel.
  std::vector<LearnedWeights> learned(variants.size());
  tbb::parallel_for(std::size_t{0}, variants.size(), std::size_t{1}, [&](std::size_t v) {
    learned[v] = learn_hamming_weights(
        index, db_labels, cal_codes, cal_labels, variants[v].options,
        variants[v].near_poses ? std::span<const float>(cal_pose_distances) : std::span<const float>());
  });
  const LearnedWeights& w = learned.front();
  index.set_weights(w.weights);
  if (classify) {
    // Category: the nearest entry of the union (this garment's weights for the weighted distance).
    union_index.set_weights(w.weights);
    for (GapCapture& c : caps) {
      if (c.calibration) continue;
      for (int m = 0; m < 2; ++m) {
        float d = 0;
        std::int64_t label = -1;
        union_index.search(c.code, 1, std::span(&d, 1), std::span(&label, 1),
                           m ? HammingMetric::weighted : HammingMetric::plain);
        (m ? c.category_weighted : c.category_plain) =
            category_names[static_cast<std::size_t>(category_of[static_cast<std::size_t>(label)])];
      }
    }
  }

  // Recognise every test capture with both metrics; geodesic errors on the rest mesh.
  struct Row {
    std::size_t capture;
    int predicted_plain, predicted_weighted;  // predicted rest vertex
    double error_plain, error_weighted;       // geodesic error [m]
    double search_plain_ms, search_weighted_ms;
    double error_li;  // Li et al. 2014 baseline's geodesic error [m]
  };
  std::vector<Row> rows;
  for (std::size_t i = 0; i < caps.size(); ++i) {
    if (caps[i].calibration) continue;
    const std::vector<double>& dist = held_dist[i];
    Row row{i, -1, -1, 0, 0, 0, 0, 0};
    auto error_of = [&](int vertex) { return grasp_error(dist, db.rest_mesh(), vertex, caps[i].held_rest_vertex); };
    if (li) row.error_li = error_of(caps[i].li_vertex);
    for (int m = 0; m < 2; ++m) {
      float d = 0;
      std::int64_t label = -1;
      const auto t0 = Clock::now();
      index.search(caps[i].code, 1, std::span(&d, 1), std::span(&label, 1),
                   m ? HammingMetric::weighted : HammingMetric::plain);
      const double ms = 1000 * seconds_since(t0);
      const int vertex = db.entries()[static_cast<std::size_t>(label)].grasp_vertex;
      const double err = error_of(vertex);
      (m ? row.predicted_weighted : row.predicted_plain) = vertex;
      (m ? row.error_weighted : row.error_plain) = err;
      (m ? row.search_weighted_ms : row.search_plain_ms) = ms;
    }
    rows.push_back(row);
  }

  // Domain-adaptation variants: the test captures' geodesic errors under each variant's weights; and the work of
  // the pruned search on these real codes (share of entries that needed the full Φ-shift distance).
  nlohmann::json da = nlohmann::json::array();
  HammingSearchStats stats_plain, stats_weighted;
  for (std::size_t v = 0; v < variants.size(); ++v) {
    HammingIndex vi = index;
    vi.set_weights(learned[v].weights);
    std::vector<double> errors;
    for (std::size_t i = 0; i < caps.size(); ++i) {
      if (caps[i].calibration) continue;
      float d = 0;
      std::int64_t label = -1;
      HammingSearchStats st;
      vi.search(caps[i].code, 1, std::span(&d, 1), std::span(&label, 1), HammingMetric::weighted, {}, &st);
      if (v == 0) {  // the default weights: also the plain search's work
        stats_weighted.scanned += st.scanned;
        stats_weighted.exact += st.exact;
        float dp = 0;
        std::int64_t lp = -1;
        HammingSearchStats sp;
        vi.search(caps[i].code, 1, std::span(&dp, 1), std::span(&lp, 1), HammingMetric::plain, {}, &sp);
        stats_plain.scanned += sp.scanned;
        stats_plain.exact += sp.exact;
      }
      const int vertex = db.entries()[static_cast<std::size_t>(label)].grasp_vertex;
      errors.push_back(grasp_error(held_dist[i], db.rest_mesh(), vertex, caps[i].held_rest_vertex));
    }
    const LearnedWeights& lw = learned[v];
    da.push_back({{"variant", variants[v].name},
                  {"mean_error_m", mean_of(errors)},
                  {"median_error_m", median_of(errors)},
                  {"svm_c", lw.C},
                  {"cv_rank_plain", lw.cv_rank_plain},
                  {"cv_rank_weighted", lw.cv_rank_weighted},
                  {"calibration_top1_weighted", lw.top1_weighted},
                  {"clipped_weights", lw.clipped},
                  {"svm_pairs", lw.pairs},
                  {"kept_unit_weights", lw.kept_unit},
                  {"tying", weight_tying_name(lw.tying)},
                  {"weight_min", weight_range(lw, index.layout()).first},  // how far from unit weights
                  {"weight_max", weight_range(lw, index.layout()).second},
                  {"cv_error_plain_m", lw.cv_error_plain},
                  {"cv_error_weighted_m", lw.cv_error_weighted},
                  {"cv_settings", cv_settings_json(lw)}});
  }

  std::vector<double> ep, ew, el, li_s, li_votes, rec_s, feat_ms, search_ms, search_plain_ms;
  int category_hits[3] = {0, 0, 0};  // plain, weighted, li2014
  std::string csv =
      "capture,grasp_index,held_vertex,material,predicted_plain,predicted_weighted,error_plain_m,error_weighted_m,"
      "reconstruct_s,feature_ms,search_plain_ms,search_weighted_ms";
  if (li) csv += ",predicted_li2014,error_li2014_m,li2014_s,li2014_vote_fraction";
  if (classify) csv += ",category_plain,category_weighted";
  if (classify && li) csv += ",category_li2014";
  csv += "\n";
  for (const Row& r : rows) {
    const GapCapture& c = caps[r.capture];
    ep.push_back(r.error_plain);
    ew.push_back(r.error_weighted);
    rec_s.push_back(c.reconstruct_s);
    feat_ms.push_back(c.feature_ms);
    search_ms.push_back(r.search_weighted_ms);
    search_plain_ms.push_back(r.search_plain_ms);
    csv += std::to_string(r.capture) + "," + std::to_string(c.grasp_index) + "," + std::to_string(c.held_rest_vertex) +
           "," + c.material.name + "," + std::to_string(r.predicted_plain) + "," +
           std::to_string(r.predicted_weighted) + "," + std::to_string(r.error_plain) + "," +
           std::to_string(r.error_weighted) + "," + std::to_string(c.reconstruct_s) + "," +
           std::to_string(c.feature_ms) + "," + std::to_string(r.search_plain_ms) + "," +
           std::to_string(r.search_weighted_ms);
    if (li) {
      el.push_back(r.error_li);
      li_s.push_back(c.li_s);
      li_votes.push_back(c.li_vote_fraction);
      csv += "," + std::to_string(c.li_vertex) + "," + std::to_string(r.error_li) + "," + std::to_string(c.li_s) + "," +
             std::to_string(c.li_vote_fraction);
    }
    if (classify) {
      category_hits[0] += c.category_plain == db.category();
      category_hits[1] += c.category_weighted == db.category();
      csv += "," + c.category_plain + "," + c.category_weighted;
    }
    if (classify && li) {
      category_hits[2] += c.li_category == db.category();
      csv += "," + c.li_category;
    }
    csv += "\n";
  }
  for (const GapCapture& c : caps)
    if (c.calibration) rec_s.push_back(c.reconstruct_s);

  // Geodesic-error CDF (cm): fraction of test captures with an error at most x.
  PlotOptions po;
  po.title = db.garment() + ": geodesic error of the grasp point (" + std::to_string(rows.size()) + " test captures)";
  po.x_label = "geodesic error [cm]";
  po.y_label = "fraction of captures";
  po.y_min = 0;
  po.y_max = 1;

  const double mean_search = mean_of(search_ms), mean_feat = mean_of(feat_ms);
  nlohmann::json res{{"garment", db.garment()},
                     {"category", db.category()},
                     {"database", a.db.empty() ? (out / "db").string() : a.db},
                     {"uv_grasp_points", uv_points},
                     {"grasp_points", db.grasp_points().size()},
                     {"database_entries", db.size()},
                     {"database_materials", db_materials.size()},
                     {"database_seconds", db_seconds},
                     {"database_codes", a.db_codes},
                     {"database_code_seconds", db_code_seconds},
                     {"calibration_captures", n_cal},
                     {"test_captures", rows.size()},
                     {"frames", rig.frames},
                     {"voxels_per_metre", rig.voxels_per_metre},
                     {"mean_error_plain_m", mean_of(ep)},
                     {"median_error_plain_m", median_of(ep)},
                     {"mean_error_weighted_m", mean_of(ew)},
                     {"median_error_weighted_m", median_of(ew)},
                     {"calibration_top1_plain", w.top1_plain},
                     {"calibration_top1_weighted", w.top1_weighted},
                     {"svm_pairs", w.pairs},
                     {"clipped_weights", w.clipped},
                     {"mean_feature_ms", mean_feat},
                     {"mean_search_ms", mean_search},
                     {"mean_recognition_ms", mean_feat + mean_search},
                     {"mean_reconstruction_s", mean_of(rec_s)},
                     {"total_seconds", seconds_since(t_total)},
                     {"seed", common.seed},
                     {"captures_cached", captures_cached},
                     {"csv", (out / "captures.csv").string()},
                     {"cdf_plot", (out / "error_cdf.png").string()}};
  // The method table: one row per method (time per garment: recognition only, the reconstruction excluded).
  nlohmann::json methods = nlohmann::json::array({{{"method", "plain"},
                                                   {"mean_error_m", mean_of(ep)},
                                                   {"median_error_m", median_of(ep)},
                                                   {"mean_seconds", 1e-3 * (mean_feat + mean_of(search_plain_ms))}},
                                                  {{"method", "weighted"},
                                                   {"mean_error_m", mean_of(ew)},
                                                   {"median_error_m", median_of(ew)},
                                                   {"mean_seconds", 1e-3 * (mean_feat + mean_search)}}});
  if (li) {
    methods.push_back({{"method", "li2014"},
                       {"mean_error_m", mean_of(el)},
                       {"median_error_m", median_of(el)},
                       {"mean_seconds", mean_of(li_s)}});
    res["mean_error_li2014_m"] = mean_of(el);
    res["median_error_li2014_m"] = median_of(el);
    res["mean_li2014_s"] = mean_of(li_s);
    res["mean_li2014_vote_fraction"] = mean_of(li_votes);
    res["li2014_views"] = a.views;
    res["li2014_database_views"] = views.ntotal();
    res["li2014_database_seconds"] = li_db_seconds;
  }
  res["methods"] = methods;
  res["domain_adaptation"] = da;
  res["weighted_vs_plain"] = paired_comparison(ew, ep, derive_rng(common.seed, 900000));
  res["svm_c"] = w.C;
  res["cv_rank_plain"] = w.cv_rank_plain;
  res["cv_rank_weighted"] = w.cv_rank_weighted;
  res["kept_unit_weights"] = w.kept_unit;
  res["tying"] = weight_tying_name(w.tying);
  // Pruned search on the real test codes: the share of database entries that got the full Φ-shift distance.
  res["search_exact_fraction_plain"] =
      static_cast<double>(stats_plain.exact) / static_cast<double>(std::max<std::int64_t>(stats_plain.scanned, 1));
  res["search_exact_fraction_weighted"] = static_cast<double>(stats_weighted.exact) /
                                          static_cast<double>(std::max<std::int64_t>(stats_weighted.scanned, 1));
  {
    // What domain adaptation can learn: per layer and per ring, how often a cell disagrees between the test
    // captures and the entries of their own pose, and of other poses; and between database entries of one pose
    // (other materials) and of other poses.
    std::vector<std::uint64_t> test_codes;
    std::vector<std::int64_t> test_labels;
    for (const GapCapture& c : caps)
      if (!c.calibration) {
        test_codes.insert(test_codes.end(), c.code.begin(), c.code.end());
        test_labels.push_back(c.grasp_index);
      }
    std::vector<std::int64_t> self(db_labels.size());
    std::iota(self.begin(), self.end(), 0);
    res["cell_mismatch"] = {
        {"test_captures",
         cell_mismatch_json(cell_mismatch_rates(index, db_labels, test_codes, test_labels), index.layout())},
        {"database",
         cell_mismatch_json(cell_mismatch_rates(index, db_labels, index.codes(), db_labels, self), index.layout())}};
  }
  if (a.calibration_draws > 0) {
    // The same gap captures split again and again: which 5 poses calibrate is itself a random choice.
    CalibrationDrawsInput in;
    in.index = &index;
    in.db_labels = db_labels;
    std::vector<std::uint64_t> codes;
    for (std::size_t i = 0; i < caps.size(); ++i) {
      const GapCapture& c = caps[i];
      codes.insert(codes.end(), c.code.begin(), c.code.end());
      in.poses.push_back(c.grasp_index);
      append_pose_distances(i, in.pose_distances);
      for (const GarmentDatabaseEntry& e : db.entries())
        in.errors.push_back(grasp_error(held_dist[i], db.rest_mesh(), e.grasp_vertex, c.held_rest_vertex));
    }
    in.codes = codes;
    res["calibration_draws"] =
        evaluate_calibration_draws(in, variants, n_cal, a.calibration_draws, derive_rng(common.seed, 800000)());
  }
  if (classify) {
    const double n = std::max<double>(1, static_cast<double>(rows.size()));
    nlohmann::json ca{{"plain", category_hits[0] / n},
                      {"weighted", category_hits[1] / n},
                      {"categories", category_names},
                      {"database_entries", union_index.ntotal()}};
    if (li) ca["li2014"] = category_hits[2] / n;
    nlohmann::json garments = nlohmann::json::array({db.garment()});
    for (const CategoryDatabase& c : others) garments.push_back(c.garment);
    ca["garments"] = garments;
    res["category_accuracy"] = ca;
  }
  if (!a.unseen.meshes.empty()) {
    UnseenContext uc;
    uc.db = &db;
    uc.index = &index;
    if (classify) {
      uc.union_index = &union_index;
      uc.category_of = &category_of;
      uc.category_names = &category_names;
    }
    uc.db_materials = db_materials;
    uc.rig = rig;
    uc.features = fo;
    uc.simulation.settle_speed = a.settle_speed;
    uc.simulation.max_steps = a.max_steps;
    uc.max_sim_vertices = a.max_sim_vertices;
    uc.spacing = a.spacing;
    uc.seed = common.seed;
    uc.out = out;
    res["unseen"] = evaluate_unseen_garments(a.unseen, uc);
  }
  res["total_seconds"] = seconds_since(t_total);
  fs::create_directories(out);
  std::vector<PlotSeries> curves{error_cdf_series(ep, "plain Hamming"),
                                 error_cdf_series(ew, "weighted (domain adaptation)")};
  if (li) curves.push_back(error_cdf_series(el, "Li et al. 2014 (per-frame NN + vote)"));
  write_line_plot(out / "error_cdf.png", curves, po);
  write_text(out / "captures.csv", csv);
  write_text(out / "result.json", res.dump(1) + "\n");
  print_result(common, res);
  return 0;
}

}  // namespace

void register_eval_garment(Registration r) {
  CLI::App& group = command_group(r.root, "eval", "Evaluations (measured figures, plots)");
  auto a = std::make_shared<Args>();
  CLI::App* sub = group.add_subcommand(
      "garment", "Garment pose recognition end to end: database, gap captures, weights, geodesic errors (seed §4.5)");
  sub->add_option("--mesh", a->mesh, "Garment mesh (OBJ with its UVs, PLY, OFF, STL)");
  sub->add_option("--scale", a->scale, "Scale of the file's units to metres")->check(CLI::PositiveNumber);
  sub->add_option("--category", a->category, "Garment category (sweater, jeans, shorts, ...)");
  sub->add_option("--garment", a->garment, "Garment name (default: the mesh file's stem)");
  sub->add_option("--out", a->out, "Output folder (db/, captures.csv, error_cdf.png, result.json)")->required();
  sub->add_option("--db", a->db, "Reuse this garment database instead of simulating one");
  sub->add_option("--spacing", a->spacing, "Grasp-point spacing [m]")->check(CLI::PositiveNumber);
  sub->add_option("--limit-grasps", a->limit_grasps, "Keep at most N grasp points (even stride; 0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--materials", a->materials, "Database materials (see garment simulate)");
  sub->add_option("--calibration-poses", a->calibration_poses, "Calibration poses (seed: 5)")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--test-poses", a->test_poses, "At most N test poses (0 = all the others)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--offset-probability", a->offset_probability,
                  "Probability that a capture's held point moves to a neighbouring vertex")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--frames", a->frames, "Frames per turn (seed: ~300)")->check(CLI::Range(1, 100000));
  sub->add_option("--voxels-per-metre", a->voxels_per_metre, "TSDF resolution (seed: 384)")->check(CLI::PositiveNumber);
  sub->add_option("--volume-dims", a->volume_dims, "TSDF voxels X,Y(up),Z (default: 1 x 2 x 2 m)");
  sub->add_option("--max-sim-vertices", a->max_sim_vertices, "Coarsen larger meshes for simulation")
      ->check(CLI::Range(4, 1000000));
  sub->add_option("--max-steps", a->max_steps, "Simulation step cap")->check(CLI::Range(1, 10000000));
  sub->add_option("--settle-speed", a->settle_speed, "Stationary below this largest vertex speed [m/s]")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--known-rotation", a->known_rotation, "Fuse with the turntable's rotation (no ICP compensation)");
  sub->add_option("--db-codes", a->db_codes,
                  "Database codes: capture (noise-free virtual capture + fusion, known rotation) or direct (mesh)")
      ->check(CLI::IsMember({"capture", "direct"}));
  sub->add_option("--db-frames", a->db_frames, "Frames of a database entry's virtual capture")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--code-cache", a->code_cache, "Keep database codes here and reuse them across runs");
  sub->add_flag("--db-noise", a->db_noise, "Kinect noise in the database's virtual captures (default: noise-free)");
  sub->add_option("--svm-c-grid", a->svm_c_grid,
                  "Domain adaptation: the C grid of every cross-validated variant (C,...)")
      ->delimiter(',');
  sub->add_option("--da-variants", a->da_variants,
                  "Domain adaptation: run only these variants (NAME,...; the first is reported as weighted)")
      ->delimiter(',');
  sub->add_option("--calibration-draws", a->calibration_draws,
                  "Domain adaptation: also split the captures R more times (seeded), each draw's weights learned from "
                  "--calibration-poses of them and tested on the rest (give --test-poses 0)")
      ->check(CLI::Range(0, 100000));
  sub->add_option("--views", a->views, "Li et al. 2014 baseline: rendered depth views per database entry")
      ->check(CLI::Range(1, 3600));
  sub->add_flag("--no-baseline", a->no_baseline, "Skip the Li et al. 2014 per-frame baseline");
  sub->add_option("--other-db", a->other_db,
                  "Category classification: other garments' databases (DB1,DB2,...; e.g. OUT/db of earlier runs)");
  sub->add_option("--unseen", a->unseen.meshes,
                  "Unseen garments (seed §4.5.4): meshes M1,M2,... recognised against this database with its weights")
      ->delimiter(',');
  sub->add_option("--unseen-scale", a->unseen.scale, "Scale of the unseen meshes' units to metres")
      ->check(CLI::PositiveNumber);
  sub->add_option("--unseen-poses", a->unseen.poses, "Grasp points captured per unseen garment")
      ->check(CLI::Range(1, 100000));
  sub->add_option("--unseen-marked", a->unseen.marked, "Marked rest meshes written per unseen garment")
      ->check(CLI::NonNegativeNumber);
  add_common_options(*sub, r.common);
  sub->callback([a, &run = r.run, &common = r.common] {
    run = [a, &common] {
      if (a->db.empty() && (a->mesh.empty() || a->category.empty()))
        throw UsageError("eval garment: give --mesh M --category C, or --db DB");
      return run_eval(*a, common);
    };
  });
}

}  // namespace mrf3d::cli

// mrf3d garment capture | index | learn-weights | recognize: the recognition half of garment pose estimation
// (seed §4.3): turntable capture of a hanging garment, reconstruction, the Algorithm 3 code, the database index,
// the learned weighted Hamming distance (eq. 4.4–4.5) and the nearest-entry grasp point.
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <numeric>
#include <optional>

#include "cli_common.h"
#include "cli_parse.h"
#include "garment_cli_common.h"
#include "mrf3d/garment/compute_garment_feature.h"
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/hamming_distance.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/garment/learn_hamming_weights.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/seconds_since.h"

namespace mrf3d::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Rig options shared by the subcommands (defaults: the seed's geometry and volume).
struct RigArgs {
  HangingCaptureOptions rig;  // the options filled in
  std::string volume_dims;    // "X,Y,Z"
  bool no_noise = false;      // --no-noise
};

void add_rig_options(CLI::App& sub, RigArgs& a, bool capture) {
  sub.add_option("--frames", a.rig.frames, "Frames over one turn (seed: ~300)")->check(CLI::Range(1, 100000));
  sub.add_option("--grasp-height", a.rig.grasp_height, "Held point above the floor [m]");
  sub.add_option("--camera-height", a.rig.camera_height, "Sensor above the floor [m] (seed: 1.2)");
  sub.add_option("--camera-distance", a.rig.camera_distance, "Sensor distance from the rotation axis [m]");
  sub.add_option("--voxels-per-metre", a.rig.voxels_per_metre, "TSDF resolution (seed: 384)")
      ->check(CLI::PositiveNumber);
  sub.add_option("--volume-dims", a.volume_dims, "TSDF voxels X,Y(up),Z (seed: 384,768,768)");
  if (capture) {
    sub.add_flag("--no-noise", a.no_noise, "Noise-free depth (no Kinect noise model)");
  } else {
    sub.add_flag("--known-rotation", a.rig.known_rotation,
                 "Fuse with the turntable's rotation instead of ICP rotation compensation");
  }
}

void finish_rig(RigArgs& a, std::uint64_t seed) {
  if (!a.volume_dims.empty()) {
    const std::vector<double> d = parse_numbers(a.volume_dims, 3, "--volume-dims");
    a.rig.volume_dims = Eigen::Vector3i(static_cast<int>(d[0]), static_cast<int>(d[1]), static_cast<int>(d[2]));
  }
  a.rig.noise = !a.no_noise;
  a.rig.seed = seed;
}

GarmentDatabase load_database(const std::string& dir) {
  return naming_input(dir, [&] { return GarmentDatabase::load(dir); });
}

// The rig of a capture folder: its hanging.json, else the command-line rig. Fusion choices stay the command's.
HangingCaptureOptions rig_of(const fs::path& dir, const HangingCaptureOptions& fallback, HangingCaptureTruth& truth) {
  HangingCaptureOptions rig = fallback;
  if (read_hanging_capture_json(dir, rig, truth)) {
    rig.known_rotation = fallback.known_rotation;
  } else {
    spdlog::warn("{}: no hanging.json; assuming the command-line rig", dir.string());
  }
  return rig;
}

// Reconstructs a capture folder and extracts its code; times both.
struct CaptureCode {
  GarmentFeature feature;     // the code
  double reconstruct_s = 0;   // fusion (segmentation, ICP, integration)
  double feature_ms = 0;      // feature extraction
  HangingCaptureTruth truth;  // from hanging.json
  int frames = 0;             // frames fused
};

CaptureCode code_of_capture(const fs::path& dir, const HangingCaptureOptions& fallback, int max_frames,
                            const GarmentFeatureOptions& features) {
  CaptureCode c;
  const HangingCaptureOptions rig = rig_of(dir, fallback, c.truth);
  return naming_input(dir.string(), [&] {
    HangingReconstruction r;
    {
      ProgressBar bar("reconstruct", max_frames > 0 ? std::min(max_frames, rig.frames) : rig.frames);
      r = reconstruct_hanging_capture_folder(dir, rig, max_frames, [&] { bar.advance(); });
    }
    c.reconstruct_s = r.fuse_seconds;
    c.frames = r.frames;
    const auto t0 = Clock::now();
    c.feature = compute_volume_feature(*r.volume, r.world_to_garment, features);
    c.feature_ms = 1000 * seconds_since(t0);
    return c;
  });
}

nlohmann::json entry_json(const GarmentDatabase& db, std::size_t e) {
  const GarmentDatabaseEntry& entry = db.entries()[e];
  const Eigen::Vector3f p = db.rest_mesh().vertices().row(entry.grasp_vertex).transpose();
  return {{"entry", e},
          {"grasp_index", entry.grasp_index},
          {"grasp_vertex", entry.grasp_vertex},
          {"grasp_position_m", {p.x(), p.y(), p.z()}},
          {"material", entry.material.name},
          {"garment", entry.garment},
          {"category", entry.category}};
}

}  // namespace

void register_garment_recognize(Registration r) {
  CLI::App& group = command_group(r.root, "garment", "Garment pose recognition (seed chapter 4)");

  // --- capture ---------------------------------------------------------------------------------------------------
  {
    struct Args {
      std::string db, mesh, out;
      int entry = -1;
      RigArgs rig;
    };
    auto a = std::make_shared<Args>();
    CLI::App* sub = group.add_subcommand("capture", "Simulate the turntable capture of a hanging garment");
    sub->add_option("--db", a->db, "Garment database folder (with --entry)");
    sub->add_option("--entry", a->entry, "Database entry to capture")->check(CLI::NonNegativeNumber);
    sub->add_option("--mesh", a->mesh, "Or a hanging mesh (metres, held point at the origin, gravity -z)");
    sub->add_option("--out", a->out, "Capture folder to write")->required();
    add_rig_options(*sub, a->rig, true);
    add_common_options(*sub, r.common);
    sub->callback([a, &run = r.run, &common = r.common] {
      run = [a, &common] {
        finish_rig(a->rig, common.seed);
        TriangleMesh mesh;
        HangingCaptureTruth truth;
        if (!a->db.empty()) {
          if (a->entry < 0) throw UsageError("garment capture: --db needs --entry");
          const GarmentDatabase db = load_database(a->db);
          if (static_cast<std::size_t>(a->entry) >= db.size())
            throw InputError(a->db, "entry " + std::to_string(a->entry),
                             "the database has " + std::to_string(db.size()) + " entries");
          const GarmentDatabaseEntry& e = db.entries()[static_cast<std::size_t>(a->entry)];
          mesh = e.hanging_mesh;
          truth = {e.garment, e.grasp_index, e.grasp_vertex, e.material.name, a->entry};
        } else if (!a->mesh.empty()) {
          mesh = naming_input(a->mesh, [&] { return read_triangle_mesh(a->mesh); });
        } else {
          throw UsageError("garment capture: give --db DB --entry I or --mesh M");
        }
        const auto t0 = Clock::now();
        {
          ProgressBar bar("capture", a->rig.rig.frames);
          write_hanging_capture(a->out, mesh, a->rig.rig, truth, [&] { bar.advance(); });
        }
        print_result(common, {{"out", a->out},
                              {"frames", a->rig.rig.frames},
                              {"seconds", seconds_since(t0)},
                              {"noise", a->rig.rig.noise}});
        return 0;
      };
    });
  }

  // --- index -----------------------------------------------------------------------------------------------------
  {
    struct Args {
      std::string db, out;
      bool via_capture = false;
      int inside_rays = 8;
      RigArgs rig;
    };
    auto a = std::make_shared<Args>();
    CLI::App* sub = group.add_subcommand("index", "Build the Hamming index of a garment database's codes");
    sub->add_option("--db", a->db, "Garment database folder")->required();
    sub->add_option("--out", a->out, "Index file to write")->required();
    sub->add_flag("--via-capture", a->via_capture,
                  "Code each entry through a simulated capture + fusion (slow) instead of the direct inside test");
    sub->add_option("--inside-rays", a->inside_rays, "Horizontal rays of the inside test")->check(CLI::Range(1, 256));
    add_rig_options(*sub, a->rig, true);
    add_common_options(*sub, r.common);
    sub->callback([a, &run = r.run, &common = r.common] {
      run = [a, &common] {
        finish_rig(a->rig, common.seed);
        const GarmentDatabase db = load_database(a->db);
        if (db.size() == 0) throw InputError(a->db, "", "the database has no entry");
        GarmentFeatureOptions fo;
        fo.inside_rays = a->inside_rays;
        HammingIndex index(fo.layout);
        const auto t0 = Clock::now();
        {
          ProgressBar bar("index", static_cast<std::int64_t>(db.size()));
          for (std::size_t e = 0; e < db.size(); ++e) {
            const TriangleMesh& mesh = db.entries()[e].hanging_mesh;
            GarmentFeature f;
            if (a->via_capture) {
              HangingCaptureOptions rig = a->rig.rig;
              rig.seed = derive_rng(common.seed, e)();
              const HangingReconstruction rec = reconstruct_hanging_garment(mesh, rig);
              f = compute_volume_feature(*rec.volume, rec.world_to_garment, fo);
            } else {
              f = compute_mesh_feature(mesh, fo);
            }
            const std::int64_t id = static_cast<std::int64_t>(e);
            index.add(f.code, std::span(&id, 1));
            bar.advance();
          }
        }
        const double s = seconds_since(t0);
        nlohmann::json meta{{"feature", a->via_capture ? "capture" : "direct"},
                            {"inside_rays", fo.inside_rays},
                            {"mesh_samples", fo.mesh_samples},
                            {"garment", db.garment()},
                            {"entries", db.size()}};
        if (a->via_capture) meta["rig"] = hanging_capture_to_json(a->rig.rig);
        index.metadata = meta.dump();
        index.save(a->out);
        print_result(common, {{"out", a->out},
                              {"entries", db.size()},
                              {"feature", a->via_capture ? "capture" : "direct"},
                              {"seconds", s},
                              {"ms_per_entry", 1000 * s / static_cast<double>(db.size())}});
        return 0;
      };
    });
  }

  // --- learn-weights ---------------------------------------------------------------------------------------------
  {
    struct Args {
      std::string db, index, out;
      std::vector<std::string> calibration;
      double c = 0;                    // 0: chosen by cross-validation
      bool plain_regulariser = false;  // ‖w‖² instead of ‖w − α·1‖²
      bool untied = false;
      int max_negatives = 0, frames = 0;
      RigArgs rig;
    };
    auto a = std::make_shared<Args>();
    CLI::App* sub =
        group.add_subcommand("learn-weights", "Learn the weighted Hamming distance from calibration captures");
    sub->add_option("--db", a->db, "Garment database folder")->required();
    sub->add_option("--index", a->index, "Index of the database (mrf3d garment index)")->required();
    sub->add_option("--out", a->out, "Index file to write, with the learned weights")->required();
    sub->add_option("calibration", a->calibration, "Calibration capture folders (their hanging.json names the pose)")
        ->required();
    sub->add_option("--C", a->c, "SVM penalty; fixes C instead of choosing it by cross-validation (seed: 10)")
        ->check(CLI::PositiveNumber);
    sub->add_flag("--plain-regulariser", a->plain_regulariser,
                  "Regularise ‖w‖² (seed eq. 4.5) instead of the deviation from unit weights");
    sub->add_flag("--untied", a->untied, "One weight per bit instead of one per (layer, ring)");
    sub->add_option("--max-negatives", a->max_negatives, "Hardest negatives per query (0 = all)")
        ->check(CLI::NonNegativeNumber);
    sub->add_option("--use-frames", a->frames, "Fuse only the first N frames of each capture")
        ->check(CLI::NonNegativeNumber);
    add_rig_options(*sub, a->rig, false);
    add_common_options(*sub, r.common);
    sub->callback([a, &run = r.run, &common = r.common] {
      run = [a, &common] {
        finish_rig(a->rig, common.seed);
        const GarmentDatabase db = load_database(a->db);
        HammingIndex index = HammingIndex::load(a->index);
        std::vector<std::int64_t> db_labels;
        for (const std::int64_t id : index.ids()) {
          if (id < 0 || static_cast<std::size_t>(id) >= db.size())
            throw InputError(a->index, "id " + std::to_string(id), "is not an entry of " + a->db);
          db_labels.push_back(db.entries()[static_cast<std::size_t>(id)].grasp_index);
        }
        GarmentFeatureOptions fo;
        std::vector<std::uint64_t> queries;
        std::vector<std::int64_t> labels;
        for (const std::string& dir : a->calibration) {
          const CaptureCode c = code_of_capture(dir, a->rig.rig, a->frames, fo);
          if (c.truth.grasp_index < 0)
            throw InputError(dir + "/hanging.json", "truth.grasp_index", "a calibration capture needs its true pose");
          queries.insert(queries.end(), c.feature.code.begin(), c.feature.code.end());
          labels.push_back(c.truth.grasp_index);
        }
        LearnWeightsOptions o;
        if (a->c > 0) {
          o.C = a->c;
          o.c_grid.clear();
        }
        o.toward_uniform = !a->plain_regulariser;
        o.tying = a->untied ? WeightTying::per_bit : WeightTying::cell_column;
        o.max_negatives = a->max_negatives;
        const LearnedWeights w = learn_hamming_weights(index, db_labels, queries, labels, o);
        index.set_weights(w.weights);
        index.save(a->out);
        print_result(common, {{"out", a->out},
                              {"calibration_captures", labels.size()},
                              {"pairs", w.pairs},
                              {"clipped_negative_weights", w.clipped},
                              {"fallback_unit_weights", w.fallback},
                              {"calibration_top1_plain", w.top1_plain},
                              {"calibration_top1_weighted", w.top1_weighted},
                              {"svm_c", w.C},
                              {"cv_rank_plain", w.cv_rank_plain},
                              {"cv_rank_weighted", w.cv_rank_weighted},
                              {"kept_unit_weights", w.kept_unit}});
        return 0;
      };
    });
  }

  // --- recognize -------------------------------------------------------------------------------------------------
  {
    struct Args {
      std::string db, index, capture, marked, metric = "auto";
      int frames = 0;
      RigArgs rig;
    };
    auto a = std::make_shared<Args>();
    CLI::App* sub = group.add_subcommand("recognize", "Recognize the grasp point of a captured hanging garment");
    sub->add_option("--db", a->db, "Garment database folder")->required();
    sub->add_option("capture", a->capture, "Capture folder (mrf3d garment capture, or a real one)")->required();
    sub->add_option("--index", a->index, "Index (default: direct codes of the database, computed now)");
    sub->add_option("--metric", a->metric, "plain | weighted | auto (weighted when the index has weights)")
        ->check(CLI::IsMember({"plain", "weighted", "auto"}));
    sub->add_option("--marked", a->marked, "Write the rest mesh with predicted (red) and true (yellow) grasp points");
    sub->add_option("--use-frames", a->frames, "Fuse only the first N frames")->check(CLI::NonNegativeNumber);
    add_rig_options(*sub, a->rig, false);
    add_common_options(*sub, r.common);
    sub->callback([a, &run = r.run, &common = r.common] {
      run = [a, &common] {
        finish_rig(a->rig, common.seed);
        const GarmentDatabase db = load_database(a->db);
        if (db.size() == 0) throw InputError(a->db, "", "the database has no entry");
        GarmentFeatureOptions fo;
        HammingIndex index(fo.layout);
        if (!a->index.empty()) {
          index = HammingIndex::load(a->index);
        } else {
          for (std::size_t e = 0; e < db.size(); ++e) {
            const std::int64_t id = static_cast<std::int64_t>(e);
            index.add(compute_mesh_feature(db.entries()[e].hanging_mesh, fo).code, std::span(&id, 1));
          }
        }
        const HammingMetric metric = a->metric == "weighted" || (a->metric == "auto" && index.has_weights())
                                         ? HammingMetric::weighted
                                         : HammingMetric::plain;
        const CaptureCode c = code_of_capture(a->capture, a->rig.rig, a->frames, fo);
        float distance = 0;
        std::int64_t label = -1;
        int shift = 0;
        const auto t0 = Clock::now();
        index.search(c.feature.code, 1, std::span(&distance, 1), std::span(&label, 1), metric, std::span(&shift, 1));
        const double search_ms = 1000 * seconds_since(t0);
        if (label < 0 || static_cast<std::size_t>(label) >= db.size())
          throw InputError(a->index, "id " + std::to_string(label), "is not an entry of " + a->db);
        const std::size_t e = static_cast<std::size_t>(label);
        nlohmann::json result = entry_json(db, e);
        result["distance"] = distance;
        result["metric"] = metric == HammingMetric::weighted ? "weighted" : "plain";
        result["sector_shift"] = shift;
        result["frames"] = c.frames;
        result["reconstruction_seconds"] = c.reconstruct_s;
        result["feature_ms"] = c.feature_ms;
        result["search_ms"] = search_ms;
        result["recognition_ms"] = c.feature_ms + search_ms;
        auto cylinder = [](const GarmentFeature& f) {
          return nlohmann::json{{"axis_m", {f.axis.x(), f.axis.y()}},
                                {"top_m", f.top},
                                {"bottom_m", f.bottom},
                                {"radius_m", f.radius},
                                {"inside_cells", f.inside_cells}};
        };
        result["query_cylinder"] = cylinder(c.feature);
        result["matched_cylinder"] = cylinder(compute_mesh_feature(db.entries()[e].hanging_mesh, fo));
        const int predicted_vertex = db.entries()[e].grasp_vertex;
        int true_vertex = c.truth.grasp_vertex;
        if (c.truth.grasp_index >= 0) {
          result["true_grasp_index"] = c.truth.grasp_index;
          result["correct"] = c.truth.grasp_index == db.entries()[e].grasp_index;
          // The true pose's entries: their distances to the query (why the right answer lost, when it did).
          nlohmann::json truth_entries = nlohmann::json::array();
          for (std::size_t t = 0; t < db.size(); ++t) {
            if (db.entries()[t].grasp_index != c.truth.grasp_index) continue;
            const GarmentFeature tf = compute_mesh_feature(db.entries()[t].hanging_mesh, fo);
            const std::span<const std::uint64_t> tc(index.codes().data() + t * static_cast<std::size_t>(index.words()),
                                                    static_cast<std::size_t>(index.words()));
            truth_entries.push_back({{"entry", t},
                                     {"material", db.entries()[t].material.name},
                                     {"distance", rotation_invariant_hamming(tc, c.feature.code, fo.layout)},
                                     {"cylinder", cylinder(tf)}});
          }
          result["true_entries"] = truth_entries;
          if (true_vertex < 0 && static_cast<std::size_t>(c.truth.grasp_index) < db.grasp_points().size())
            true_vertex = db.grasp_points()[static_cast<std::size_t>(c.truth.grasp_index)].vertex;
        }
        if (true_vertex >= 0 && true_vertex < db.rest_mesh().num_vertices()) {
          result["true_grasp_vertex"] = true_vertex;
          result["euclidean_error_m"] =
              (db.rest_mesh().vertices().row(true_vertex) - db.rest_mesh().vertices().row(predicted_vertex)).norm();
        }
        if (!a->marked.empty()) {
          write_triangle_mesh(a->marked, marked_rest_mesh(db.rest_mesh(), predicted_vertex, true_vertex));
          result["marked"] = a->marked;
        }
        print_result(common, result);
        return 0;
      };
    });
  }
}

}  // namespace mrf3d::cli

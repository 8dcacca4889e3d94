// mrf3d index build: the RTF retrieval index (seed ch. 2) of a database folder, one folder per category of meshes.
#include <spdlog/spdlog.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "cli_common.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/retrieval/list_category_folders.h"
#include "mrf3d/retrieval/multiview_depth_index.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/retrieval/shape_google_index.h"
#include "mrf3d/retrieval/sisi_feature_file.h"
#include "mrf3d/sensor/scan_mesh.h"
#include "mrf3d/util/fnv1a_hash.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/seconds_since.h"
#include "retrieval_common.h"

namespace mrf3d::cli {
namespace {
// --feature-cache: one shape's features, computed once. The file name hashes everything that shapes them — the
// mesh file's bytes, the SISI settings, the seed stream (seed, model index, scan index) and the scan views — so
// another database order, setting or seed misses instead of reading stale features. An unreadable entry is
// recomputed and replaced (with a warning); a cache folder is only ever read by mrf3d index build.
SisiFeatures cached_sisi_features(const std::filesystem::path& dir, std::uint64_t key,
                                  const std::function<SisiFeatures()>& compute) {
  if (dir.empty()) return compute();
  char name[32];
  std::snprintf(name, sizeof name, "%016llx.sisi", static_cast<unsigned long long>(key));
  const std::filesystem::path path = dir / name;
  if (std::filesystem::exists(path)) {
    try {
      return read_sisi_features(path);
    } catch (const Error& e) {
      spdlog::warn("index build: feature cache entry unreadable, recomputing it: {}", e.what());
    }
  }
  SisiFeatures f = compute();
  write_sisi_features(path, f);
  return f;
}
}  // namespace

void register_index(Registration r) {
  struct Args {
    std::string db, out;
    RtfIndexOptions options;
    SisiOptions sisi;
    bool baselines = false;
    std::string feature_cache;          // --feature-cache folder (empty: none)
    int train_scans = 8;                // virtual scans per model added to its training features (0 = none)
    std::vector<int> scan_views{2, 4};  // their view counts: uniform in [min, max]
  };
  auto args = std::make_shared<Args>();
  CLI::App& group = command_group(r.root, "index", "Build and inspect shape-retrieval indexes");
  CLI::App* sub = group.add_subcommand(
      "build", "Build the RTF retrieval index (unary forest over SISI features, per-model voxel forests)");
  sub->add_option("--db", args->db, "Database folder: one sub-folder per category of mesh files")->required();
  sub->add_option("--out", args->out, "Index file to write")->required();
  RtfIndexOptions& o = args->options;
  sub->add_option("--trees", o.unary_trees, "Trees of the unary forest")->check(CLI::Range(1, 4096));
  sub->add_option("--depth", o.unary_depth, "Depth of the unary trees")->check(CLI::Range(1, 30));
  sub->add_option("--voxel-grid", o.voxel_grid, "Voxels per side of a model's bounding box (d)")
      ->check(CLI::Range(1, 16));
  sub->add_option("--voxel-trees", o.voxel_trees, "Trees of each model's voxel forest")->check(CLI::Range(1, 256));
  sub->add_option("--voxel-depth", o.voxel_depth, "Depth of the voxel trees")->check(CLI::Range(1, 30));
  sub->add_option("--nonzeros", o.split.nonzeros, "Non-zero coordinates of a random split direction (0 = dense)")
      ->check(CLI::Range(0, 4096));
  sub->add_option("--directions", o.split.num_directions, "Random split directions tried per node")
      ->check(CLI::Range(1, 4096));
  sub->add_option("--sample-fraction", o.sample_fraction, "Features per unary tree (subsample fraction)")
      ->check(CLI::Range(0.001, 1.0));
  sub->add_option("--lambda", o.lambda, "Default λ of H = λI + (1-λ)V stored in the index")
      ->check(CLI::Range(0.001, 1.0));
  sub->add_option("--unary-floor", o.unary_floor,
                  "ε of the unary's log(1 + μ/ε) patch pooling stored in the index (0 = the seed's plain sum)")
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--neighbours", o.neighbours, "k of the query's nearest-keypoint graph")->check(CLI::Range(1, 256));
  sub->add_option("--rerank", o.rerank_candidates, "Models re-ranked by the pairwise term (0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--spacing", args->sisi.spacing,
                  "SISI sample spacing as a fraction of the shape's diameter (0 = a fixed count, --samples)")
      ->check(CLI::Range(0.0, 0.5));
  sub->add_option("--samples", args->sisi.samples, "SISI surface samples with --spacing 0 (detector resolution)")
      ->check(CLI::Range(100, 10000000));
  sub->add_option("--min-samples", args->sisi.min_samples, "SISI detector samples at least (with --spacing > 0)")
      ->check(CLI::Range(50, 10000000));
  sub->add_option("--max-samples", args->sisi.max_samples, "SISI detector samples at most (with --spacing > 0)")
      ->check(CLI::Range(100, 10000000));
  sub->add_option("--border-margin", args->sisi.border_margin,
                  "SISI: no keypoint within this many scales of a surface border (a scan's rim; 0 = anywhere)")
      ->check(CLI::Range(0.0, 10.0));
  sub->add_option("--min-response", args->sisi.min_response, "SISI smallest keypoint response")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--max-keypoints", args->sisi.max_keypoints, "SISI keypoints kept per shape (0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--dense-points", args->sisi.dense_points,
                  "Also describe about this many evenly spread surface points per model (training patches for the "
                  "voxel forests; 0 = keypoints only)")
      ->check(CLI::Range(0, 100000));
  sub->add_option("--dense-scales", args->sisi.dense_scales,
                  "Each dense point at the scales of its this many nearest keypoints")
      ->check(CLI::Range(1, 16));
  sub->add_option("--unary-dense", o.unary_dense_per_model, "Dense patches per model also given to the unary forest")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("!--no-voxel-dense", o.voxel_dense, "Voxel forests learn from the keypoints only");
  sub->add_flag("!--no-chance-normalize", o.chance_normalize,
                "Edge weights in units of the model's bounding-box diagonal, not of its chance match distance");
  sub->add_flag("!--no-balance", args->options.balance_models, "Do not weight the unary by 1 / (model's features)");
  sub->add_option(
         "--train-scans", args->train_scans,
         "Also train the RTF forests on the SISI features of this many seeded virtual scans of every "
         "model (Kinect noise, partial views, as `mrf3d scan`): closes the mesh-vs-scan gap of the "
         "descriptors (benchmark rtf-unary MeanAP: 0 scans 0.136, 2 scans 0.300, 8 scans 0.358 at depth 12); the "
         "baselines are not changed; 0 = mesh features only")
      ->check(CLI::Range(0, 64));
  sub->add_option("--scan-views", args->scan_views, "View counts of the training scans: MIN,MAX (uniform)")
      ->delimiter(',')
      ->expected(1, 2)
      ->check(CLI::Range(1, 1000));
  sub->add_option("--feature-cache", args->feature_cache,
                  "Keep every mesh's and training scan's SISI features in this folder and reuse them: a rebuild "
                  "with other forest settings or more --train-scans describes only what is new (the key hashes "
                  "the mesh file, the feature and scan settings and the seed; clear it after upgrading mrf3d)");
  sub->add_flag("--baselines", args->baselines,
                "Also build the baselines over the same models: OUT.shape-google (on the same SISI features) and "
                "OUT.multiview-depth, for `mrf3d eval retrieval --methods`");
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      const int views_lo = args->scan_views.front(), views_hi = args->scan_views.back();
      if (views_hi < views_lo) throw UsageError("index build: --scan-views MIN,MAX with MIN > MAX");
      const auto t0 = std::chrono::steady_clock::now();
      const auto files = list_category_folders(args->db, kMeshExtensions, 2);
      const std::filesystem::path cache_dir = args->feature_cache;
      if (!cache_dir.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(cache_dir, ec);
        if (ec || !std::filesystem::is_directory(cache_dir))
          throw InputError(args->feature_cache, "", "cannot create the feature cache folder");
      }
      RtfIndex index;
      const SisiOptions& sisi = args->sisi;
      // Training scans give keypoints only: their dense descriptors were computed and dropped (dense points come
      // from the samples without a random draw, so the keypoints are the same either way).
      SisiOptions scan_sisi = sisi;
      scan_sisi.dense_points = 0;
      {  // The feature settings (queries need them) and the training scans (provenance).
        nlohmann::json meta = nlohmann::json::parse(sisi_metadata(sisi));
        meta["train_scans"] = {{"per_model", args->train_scans}, {"views", {views_lo, views_hi}}};
        index.set_metadata(meta.dump());
      }
      std::int64_t features = 0, scan_features = 0;
      int scans_done = 0, scans_skipped = 0;
      double scan_seconds = 0;
      ShapeGoogleOptions sg_options;
      sg_options.sisi = sisi;
      ShapeGoogleIndex shape_google(sg_options);
      MultiviewDepthIndex multiview;
      double baseline_seconds = 0;
      // One model's features: its mesh's and those of its training scans, from its own seeded streams only.
      struct ModelFeatures {
        SisiFeatures mesh;        // the mesh's features (+ dense ones)
        RowMatrixXf descriptors;  // mesh then scan keypoint descriptors
        Points3f positions;       // their positions, in the model's frame
        int scans_done = 0, scans_skipped = 0;
        std::int64_t scan_features = 0;
        double scan_seconds = 0;
        std::exception_ptr error;  // the model's failure, rethrown in model order
      };
      std::vector<ModelFeatures> per_model(files.size());
      {
        // Models in parallel (each also parallel inside); every random draw comes from derive_rng(seed, model
        // index…), and the index is assembled in model order below, so it does not depend on --threads.
        ProgressBar bar("features", files.size());
        tbb::parallel_for(
            tbb::blocked_range<std::size_t>(0, files.size(), 1), [&](const tbb::blocked_range<std::size_t>& range) {
              for (std::size_t i = range.begin(); i != range.end(); ++i) {
                ModelFeatures& m = per_model[i];
                try {
                  const std::string source = files[i].path.string();
                  const TriangleMesh mesh = read_triangle_mesh(files[i].path);
                  // Cache keys (--feature-cache): the mesh's bytes, the settings and the seed stream.
                  std::uint64_t key = 0;
                  if (!cache_dir.empty()) {
                    std::ifstream in(files[i].path, std::ios::binary);
                    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
                    key = fnv1a64(
                        sisi_metadata(sisi) + "|seed " + std::to_string(common.seed) + "|model " + std::to_string(i),
                        fnv1a64(bytes));
                  }
                  Rng rng = derive_rng(common.seed, i);
                  const std::string mesh_key =
                      "mesh dense " + std::to_string(sisi.dense_points) + "," + std::to_string(sisi.dense_scales);
                  m.mesh = cached_sisi_features(cache_dir, fnv1a64(mesh_key, key), [&] {
                    return naming_input(source, [&] { return compute_sisi_features(mesh, sisi, rng, source); });
                  });
                  // Keypoints of the model's own virtual scans, in its frame: same voxel labels, scan-domain
                  // descriptors.
                  m.descriptors = m.mesh.descriptors;
                  m.positions = m.mesh.positions;
                  const auto ts = std::chrono::steady_clock::now();
                  for (int s = 0; s < args->train_scans; ++s) {
                    Rng srng = derive_rng(common.seed, 3000000 + 64 * i + static_cast<std::size_t>(s));
                    ScanOptions so;
                    so.views =
                        views_lo + static_cast<int>(srng() % static_cast<std::uint64_t>(views_hi - views_lo + 1));
                    so.seed = srng();
                    SisiFeatures sf;
                    try {
                      const std::string scan_key = "scan " + std::to_string(s) + " views " + std::to_string(views_lo) +
                                                   "," + std::to_string(views_hi);
                      sf = cached_sisi_features(cache_dir, fnv1a64(scan_key, key), [&] {
                        const ScanResult scan = scan_mesh(mesh, so);
                        return compute_sisi_features(scan.mesh, scan_sisi, srng, source + " (training scan)");
                      });
                    } catch (const Error&) {
                      ++m.scans_skipped;  // a scan that sees too little of the model: the model keeps its other
                                          // features
                      continue;
                    }
                    const Eigen::Index r0 = m.descriptors.rows(), k = sf.descriptors.rows();
                    m.descriptors.conservativeResize(r0 + k, Eigen::NoChange);
                    m.descriptors.bottomRows(k) = sf.descriptors;
                    m.positions.conservativeResize(r0 + k, Eigen::NoChange);
                    m.positions.bottomRows(k) = sf.positions;
                    m.scan_features += k;
                    ++m.scans_done;
                  }
                  m.scan_seconds = seconds_since(ts);
                } catch (...) {
                  m.error = std::current_exception();
                }
                bar.advance();
              }
            });
      }
      for (std::size_t i = 0; i < files.size(); ++i) {
        ModelFeatures& m = per_model[i];
        if (m.error) std::rethrow_exception(m.error);
        features += m.mesh.descriptors.rows();
        scan_features += m.scan_features;
        scans_done += m.scans_done;
        scans_skipped += m.scans_skipped;
        scan_seconds += m.scan_seconds;
        index.add_model(files[i].path.filename().string(), files[i].category, m.descriptors, m.positions,
                        m.mesh.dense_descriptors, m.mesh.dense_positions);
        if (args->baselines) {
          const auto tb = std::chrono::steady_clock::now();
          const std::string source = files[i].path.string(), key = files[i].path.filename().string();
          naming_input(source, [&] {
            shape_google.add_features(files[i].category, key, m.mesh);
            const TriangleMesh mesh = read_triangle_mesh(files[i].path);
            Rng mrng = derive_rng(common.seed, 1000000 + i);
            multiview.add(files[i].category, key, mesh, mrng);
          });
          baseline_seconds += seconds_since(tb);
        }
        m = ModelFeatures();  // the index holds its own copy now
      }
      const double feature_seconds = seconds_since(t0);
      Rng rng(common.seed);
      {
        ProgressBar bar("forests", static_cast<std::size_t>(index.num_models()) + 1);
        int last = 0;
        index.build(args->options, rng, [&](int done, int) {
          for (; last < done; ++last) bar.advance();
        });
      }
      index.save(args->out);
      const double secs = seconds_since(t0) - baseline_seconds;
      nlohmann::json baselines = nlohmann::json::object();
      if (args->baselines) {
        for (ShapeIndex* b : std::initializer_list<ShapeIndex*>{&shape_google, &multiview}) {
          const auto tb = std::chrono::steady_clock::now();
          Rng brng = derive_rng(common.seed, 2000000);
          b->train(brng);
          const std::string path = args->out + "." + b->method();
          b->save(path);
          baselines[b->method()] = {{"out", path},
                                    {"build_seconds", seconds_since(tb) + (b == &multiview ? baseline_seconds : 0.0)},
                                    {"index_bytes", std::filesystem::file_size(path)}};
        }
      }
      int categories = 0;
      for (std::size_t i = 0; i < files.size(); ++i) categories += i == 0 || files[i].category != files[i - 1].category;
      nlohmann::json result{{"out", args->out},
                            {"models", index.num_models()},
                            {"categories", categories},
                            {"features", features},
                            {"feature_seconds", feature_seconds},
                            {"train_scans",
                             {{"per_model", args->train_scans},
                              {"done", scans_done},
                              {"skipped", scans_skipped},
                              {"features", scan_features},
                              {"seconds", scan_seconds}}},
                            {"build_seconds", secs},
                            {"index_bytes", std::filesystem::file_size(args->out)}};
      if (args->baselines) result["baselines"] = baselines;
      print_result(common, result);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

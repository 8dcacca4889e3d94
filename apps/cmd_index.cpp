// mrf3d index build: the RTF retrieval index (seed ch. 2) of a database folder, one folder per category of meshes.
#include <chrono>
#include <filesystem>

#include "cli_common.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/retrieval/list_category_folders.h"
#include "mrf3d/retrieval/rtf_index.h"
#include "mrf3d/util/progress_bar.h"
#include "retrieval_common.h"

namespace mrf3d::cli {

void register_index(Registration r) {
  struct Args {
    std::string db, out;
    RtfIndexOptions options;
    SisiOptions sisi;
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
  sub->add_option("--neighbours", o.neighbours, "k of the query's nearest-keypoint graph")->check(CLI::Range(1, 256));
  sub->add_option("--rerank", o.rerank_candidates, "Models re-ranked by the pairwise term (0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--samples", args->sisi.samples, "SISI surface samples (detector resolution)")
      ->check(CLI::Range(100, 10000000));
  sub->add_option("--min-response", args->sisi.min_response, "SISI smallest keypoint response")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--max-keypoints", args->sisi.max_keypoints, "SISI keypoints kept per shape (0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("!--no-balance", args->options.balance_models, "Do not weight the unary by 1 / (model's features)");
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      const auto t0 = std::chrono::steady_clock::now();
      const auto files = list_category_folders(args->db, kMeshExtensions, 2);
      RtfIndex index;
      const SisiOptions& sisi = args->sisi;
      index.set_metadata(sisi_metadata(sisi));
      std::int64_t features = 0;
      {
        ProgressBar bar("features", files.size());
        for (std::size_t i = 0; i < files.size(); ++i) {
          const std::string source = files[i].path.string();
          const TriangleMesh mesh = read_triangle_mesh(files[i].path);
          Rng rng = derive_rng(common.seed, i);
          const SisiFeatures f = naming_input(source, [&] { return compute_sisi_features(mesh, sisi, rng, source); });
          index.add_model(files[i].path.filename().string(), files[i].category, f.descriptors, f.positions);
          features += f.descriptors.rows();
          bar.advance();
        }
      }
      const double feature_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      Rng rng(common.seed);
      {
        ProgressBar bar("forests", static_cast<std::size_t>(index.num_models()) + 1);
        int last = 0;
        index.build(args->options, rng, [&](int done, int) {
          for (; last < done; ++last) bar.advance();
        });
      }
      index.save(args->out);
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      int categories = 0;
      for (std::size_t i = 0; i < files.size(); ++i) categories += i == 0 || files[i].category != files[i - 1].category;
      print_result(common, {{"out", args->out},
                            {"models", index.num_models()},
                            {"categories", categories},
                            {"features", features},
                            {"feature_seconds", feature_seconds},
                            {"build_seconds", secs},
                            {"index_bytes", std::filesystem::file_size(args->out)}});
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

// mrf3d gmm: train the Gaussian-mixture patch prior of EPLL (mrf3d gmm train) and describe a prior file (gmm info).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "cli_common.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/diagnose_epll_index.h"
#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/extract_patches.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/random.h"

namespace mrf3d::cli {

namespace {
namespace fs = std::filesystem;

// Image files (PNG, JPEG, PGM, PPM) in each comma-separated folder, sorted by name; a plain file is taken as is.
std::vector<fs::path> list_images(const std::string& spec) {
  std::vector<fs::path> files;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const fs::path p(item);
    if (fs::is_regular_file(p)) {
      files.push_back(p);
      continue;
    }
    if (!fs::is_directory(p)) throw InputError(item, "", "no such folder or file");
    std::vector<fs::path> found;
    for (const auto& e : fs::directory_iterator(p)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".pgm" || ext == ".ppm"))
        found.push_back(e.path());
    }
    if (found.empty()) throw InputError(item, "", "folder holds no PNG, JPEG, PGM or PPM image");
    std::sort(found.begin(), found.end());
    files.insert(files.end(), found.begin(), found.end());
  }
  if (files.empty()) throw UsageError("--images: no folder given");
  return files;
}

// Comma-separated positive numbers (σ on the 0–255 scale) → [0, 1] scale.
std::vector<double> parse_sigmas(const std::string& spec) {
  std::vector<double> out;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    double v = 0;
    try {
      std::size_t used = 0;
      v = std::stod(item, &used);
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InputError("--sigmas", item, "not a number");
    }
    if (!(v > 0) || !std::isfinite(v)) throw InputError("--sigmas", item, "noise level must be positive");
    out.push_back(v / 255.0);
  }
  if (out.empty()) throw InputError("--sigmas", "", "no noise level given");
  return out;
}

// Grey training images: the first `limit` files (0 = all), centre-cropped to crop × crop when crop > 0.
std::vector<Eigen::MatrixXf> load_grey_images(const std::string& spec, int limit, int crop) {
  std::vector<fs::path> files = list_images(spec);
  if (limit > 0 && files.size() > static_cast<std::size_t>(limit)) files.resize(static_cast<std::size_t>(limit));
  std::vector<Eigen::MatrixXf> images;
  for (const auto& f : files) {
    Eigen::MatrixXf g = to_grey_image(read_color_image(f));
    if (crop > 0 && (g.rows() > crop || g.cols() > crop)) {
      const int ch = std::min<int>(crop, static_cast<int>(g.rows())),
                cw = std::min<int>(crop, static_cast<int>(g.cols()));
      g = Eigen::MatrixXf(g.block((g.rows() - ch) / 2, (g.cols() - cw) / 2, ch, cw));
    }
    images.push_back(std::move(g));
  }
  return images;
}
}  // namespace

void register_gmm(Registration r) {
  struct Args {
    std::string images, out, prior;
    int components = 200, iterations = 20, patch_size = 8;
    std::size_t patches = 100000;
    double regularization = 1e-6;
  };
  auto args = std::make_shared<Args>();
  CLI::App* gmm = r.root.add_subcommand("gmm", "The Gaussian-mixture patch prior of EPLL: train, info");
  gmm->require_subcommand(1);

  CLI::App* train = gmm->add_subcommand(
      "train", "Fit a zero-mean GMM (full covariances, EM) to random DC-removed grey patches of images");
  train->add_option("--images", args->images, "Image folders (or files), comma-separated; colour is converted to grey")
      ->required();
  train->add_option("--out", args->out, "Output prior file (.gmm)")->required();
  train->add_option("--components", args->components, "Mixture components K")->check(CLI::Range(1, 10000));
  train->add_option("--patches", args->patches, "Random patches drawn for training")->check(CLI::Range(1, 100000000));
  train->add_option("--iterations", args->iterations, "EM iterations")->check(CLI::Range(1, 10000));
  train->add_option("--patch-size", args->patch_size, "Patch side p (prior dimension p²)")->check(CLI::Range(2, 32));
  train->add_option("--regularization", args->regularization, "Added to each covariance's diagonal ([0,1]² scale)")
      ->check(CLI::NonNegativeNumber);
  add_common_options(*train, r.common);
  train->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      const auto t0 = std::chrono::steady_clock::now();
      const std::vector<fs::path> files = list_images(args->images);
      std::vector<Eigen::MatrixXf> images;
      images.reserve(files.size());
      for (const auto& f : files) images.push_back(to_grey_image(read_color_image(f)));
      PatchExtraction pe;
      pe.patch_size = args->patch_size;
      pe.count = args->patches;
      Rng rng(common.seed);
      const Eigen::MatrixXf patches = naming_input(args->images, [&] { return extract_patches(images, pe, rng); });
      const auto t1 = std::chrono::steady_clock::now();
      GaussianMixtureTraining opt;
      opt.components = args->components;
      opt.iterations = args->iterations;
      opt.regularization = args->regularization;
      opt.seed = common.seed;
      double last_ll = 0;
      GaussianMixture prior;
      {
        ProgressBar bar("gmm train", static_cast<std::size_t>(args->iterations));
        opt.on_iteration = [&](int, double ll) {
          last_ll = ll;
          bar.advance();
        };
        prior = naming_input(args->images, [&] { return train_gaussian_mixture(patches, opt); });
      }
      const auto t2 = std::chrono::steady_clock::now();
      write_gaussian_mixture(args->out, prior);
      const double em = std::chrono::duration<double>(t2 - t1).count();
      print_result(common, {{"out", args->out},
                            {"images", files.size()},
                            {"patches", patches.cols()},
                            {"dimension", prior.dim()},
                            {"components", prior.size()},
                            {"iterations", args->iterations},
                            {"mean_log_likelihood", last_ll},
                            {"em_seconds", em},
                            {"em_seconds_per_iteration", em / args->iterations},
                            {"seconds", std::chrono::duration<double>(t2 - t0).count()}});
      return 0;
    };
  });

  CLI::App* info = gmm->add_subcommand("info", "Describe a prior file");
  info->add_option("prior", args->prior, "Prior file (.gmm)")->required();
  add_common_options(*info, r.common);
  info->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      const GaussianMixture prior = read_gaussian_mixture(args->prior);
      double max_var = 0, min_eig = 1e300;
      for (int k = 0; k < prior.size(); ++k) {
        max_var = std::max(max_var, prior.eigenvalues[k].maxCoeff());
        min_eig = std::min(min_eig, prior.eigenvalues[k].minCoeff());
      }
      print_result(common, {{"prior", args->prior},
                            {"dimension", prior.dim()},
                            {"components", prior.size()},
                            {"largest_weight", prior.weights.maxCoeff()},
                            {"smallest_weight", prior.weights.minCoeff()},
                            {"largest_eigenvalue", max_var},
                            {"smallest_eigenvalue", min_eig}});
      return 0;
    };
  });

  struct IndexArgs {
    std::string prior, images, out, sigmas = "15,25,50";
    std::size_t patches_per_tree = 200000;
    int depth = 12, images_limit = 0, crop = 0, pairs = 48;
    bool optimize_threshold = true;
  };
  auto ia = std::make_shared<IndexArgs>();
  CLI::App* index = gmm->add_subcommand(
      "index", "Train the EPLL component index (one tree per beta, seed Algorithm 4) from exact EPLL runs");
  index->add_option("--prior", ia->prior, "GMM patch prior (.gmm)")->required();
  index->add_option("--images", ia->images, "Clean training image folders (or files), comma-separated")->required();
  index->add_option("--sigmas", ia->sigmas, "Noise levels of the training runs, 0-255 scale, comma-separated");
  index->add_option("--patches-per-tree", ia->patches_per_tree, "Training patches kept per beta")
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
  index->add_option("--depth", ia->depth, "Tree depth")->check(CLI::Range(1, 40));
  index->add_option("--images-limit", ia->images_limit, "Use only the first M images (0 = all)")
      ->check(CLI::NonNegativeNumber);
  index->add_option("--crop", ia->crop, "Centre-crop training images to this side (0 = whole)")
      ->check(CLI::NonNegativeNumber);
  index->add_option("--pairs", ia->pairs, "Component pairs (Algorithm 4 candidates) per node")
      ->check(CLI::Range(1, 10000));
  index->add_flag("--optimize-threshold,!--no-optimize-threshold", ia->optimize_threshold,
                  "Best offset per Algorithm-4 direction by an exact sweep (default; --no-...: sampled offsets)");
  index->add_option("--out", ia->out, "Output index (default: the prior's path with extension .epll-index)");
  add_common_options(*index, r.common);
  index->callback([ia, &run = r.run, &common = r.common] {
    run = [ia, &common] {
      const auto t0 = std::chrono::steady_clock::now();
      const GaussianMixture prior = read_gaussian_mixture(ia->prior);
      EpllIndexCollection col;
      col.sigmas = parse_sigmas(ia->sigmas);
      col.patches_per_tree = ia->patches_per_tree;
      col.seed = common.seed;
      const std::vector<Eigen::MatrixXf> images = load_grey_images(ia->images, ia->images_limit, ia->crop);
      std::vector<EpllIndexTrainingSet> sets;
      {
        ProgressBar bar("exact EPLL runs", images.size() * col.sigmas.size());
        col.on_run = [&] { bar.advance(); };
        sets = naming_input(ia->images, [&] { return collect_epll_index_training_sets(images, prior, col); });
      }
      const auto t1 = std::chrono::steady_clock::now();
      EpllIndexTraining tr;
      tr.tree.max_depth = ia->depth;
      tr.proposer.pairs = ia->pairs;
      tr.tree.optimize_threshold = ia->optimize_threshold;
      tr.seed = common.seed;
      EpllComponentIndex idx;
      {
        ProgressBar bar("index trees", sets.size());
        tr.on_tree = [&] { bar.advance(); };
        idx.train(prior, sets, tr);
      }
      const auto t2 = std::chrono::steady_clock::now();
      const std::string out = ia->out.empty() ? default_epll_index_path(ia->prior).string() : ia->out;
      idx.save(out);
      nlohmann::json trees = nlohmann::json::array();
      for (int i = 0; i < idx.size(); ++i)
        trees.push_back({{"beta", idx.betas()[static_cast<std::size_t>(i)]},
                         {"patches", sets[static_cast<std::size_t>(i)].labels.size()},
                         {"leaves", idx.tree(i).num_leaves()},
                         {"depth", idx.tree(i).depth()}});
      print_result(common, {{"out", out},
                            {"images", images.size()},
                            {"trees", trees},
                            {"collect_seconds", std::chrono::duration<double>(t1 - t0).count()},
                            {"train_seconds", std::chrono::duration<double>(t2 - t1).count()}});
      return 0;
    };
  });

  struct DiagArgs {
    std::string prior, train_images, test_images, depths = "8,10,12,14,16", sizes = "";
    double sigma = 25;
    std::size_t patches_per_tree = 50000;
    int images_limit = 10, test_limit = 3, crop = 96;
    bool optimize_threshold = true;
  };
  auto da = std::make_shared<DiagArgs>();
  CLI::App* diagnose = gmm->add_subcommand(
      "diagnose", "Dominant-Gaussian identification accuracy of the index vs brute force (seed Figs. 5.5, 5.6)");
  diagnose->add_option("--prior", da->prior, "GMM patch prior (.gmm)")->required();
  diagnose->add_option("--images", da->train_images, "Clean training images (folders/files)")->required();
  diagnose->add_option("--test-images", da->test_images, "Clean test images (folders/files)")->required();
  diagnose->add_option("--sigma", da->sigma, "Noise level, 0-255 scale")->check(CLI::PositiveNumber);
  diagnose->add_option("--depths", da->depths, "Tree depths, comma-separated");
  diagnose->add_option("--sizes", da->sizes, "Training-set sizes per beta at depth 12, comma-separated");
  diagnose->add_option("--patches-per-tree", da->patches_per_tree, "Training patches per beta");
  diagnose->add_option("--images-limit", da->images_limit, "Training images used")->check(CLI::NonNegativeNumber);
  diagnose->add_option("--test-limit", da->test_limit, "Test images used")->check(CLI::NonNegativeNumber);
  diagnose->add_option("--crop", da->crop, "Centre crop side of every image (0 = whole)")
      ->check(CLI::NonNegativeNumber);
  diagnose->add_flag("--optimize-threshold,!--no-optimize-threshold", da->optimize_threshold,
                     "Exact offset sweep per direction (default; --no-...: sampled offsets)");
  add_common_options(*diagnose, r.common);
  diagnose->callback([da, &run = r.run, &common = r.common] {
    run = [da, &common] {
      const GaussianMixture prior = read_gaussian_mixture(da->prior);
      auto ints = [](const std::string& spec, const std::string& name) {
        std::vector<std::size_t> v;
        std::stringstream ss(spec);
        std::string item;
        while (std::getline(ss, item, ','))
          if (!item.empty()) {
            try {
              v.push_back(static_cast<std::size_t>(std::stoul(item)));
            } catch (const std::exception&) {
              throw InputError(name, item, "not a non-negative integer");
            }
          }
        return v;
      };
      EpllIndexDiagnosis opt;
      opt.sigma = da->sigma / 255.0;
      opt.patches_per_tree = da->patches_per_tree;
      opt.depths.clear();
      for (std::size_t v : ints(da->depths, "--depths")) opt.depths.push_back(static_cast<int>(v));
      opt.training_sizes = ints(da->sizes, "--sizes");
      opt.seed = common.seed;
      opt.training.tree.optimize_threshold = da->optimize_threshold;
      const auto train = load_grey_images(da->train_images, da->images_limit, da->crop);
      const auto test = load_grey_images(da->test_images, da->test_limit, da->crop);
      const EpllIndexDiagnosisTable table =
          naming_input(da->prior, [&] { return diagnose_epll_index(prior, train, test, opt); });
      nlohmann::json rows = nlohmann::json::array();
      for (const auto& row : table.rows)
        rows.push_back({{"depth", row.depth},
                        {"training_patches_per_beta", row.training_patches},
                        {"accuracy_unary", row.accuracy_unary},
                        {"accuracy_pairwise", row.accuracy_pairwise}});
      print_result(common, {{"rows", rows}, {"test_patches", table.test_patches}});
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

// mrf3d gmm: train the Gaussian-mixture patch prior of EPLL (mrf3d gmm train) and describe a prior file (gmm info).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <sstream>

#include "cli_common.h"
#include "mrf3d/io/read_image.h"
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
}

}  // namespace mrf3d::cli

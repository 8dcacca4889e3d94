// mrf3d eval restore: EPLL denoising or non-blind deblurring of a folder of ground-truth images, every named method
// (restore/epll_methods.h) on the same degraded inputs; per-case and mean PSNR / SSIM and time per method.
//
// Images are converted to grey (BT.601 luma, [0, 1]), optionally centre-cropped (--crop). Denoising adds
// N(0, σ²) per pixel for each σ of --sigma (default 15, 25, 50 on the 0–255 scale). Deblurring blurs with every
// kernel of --kernels (default $MRF3D_DATA/images/kernels_levin09, files *.txt in name order; blur_image with the
// symmetric boundary, the same size out) and adds 1 % noise (σ = 2.55 unless --sigma is given). The noise of case c
// (image, σ, kernel, in that nesting) is drawn from derive_rng(--seed, c), so every method sees the same input and
// a case does not depend on --limit. PSNR / SSIM (peak 1) are of the result clamped to [0, 1] against the clean image;
// seconds is the wall time of the restoration call. With "exact" among the methods, each other method's mean gets
// its speed-up over exact and its PSNR loss against exact. "indexed-shortlist" runs once per --shortlist m (default
// 40 (at most K) for denoising, 8 for deblurring; several m give columns "indexed-shortlist-m<M>") and per
// --patch-stride ("-s<S>" labels where given; not given: 4 for indexed-shortlist with the default --shortlist — the
// denoising default configuration —, else 1).
// --out DIR writes DIR/restore.csv (one row per case and method, the degraded input as method "input") and
// DIR/restore_psnr.png (PSNR per image per method and σ; deblurring: mean over kernels).
// --diagnose instead runs diagnose_epll_index at the first --sigma (default 25): index trees trained on
// --train-images (default $MRF3D_DATA/images/train400, first --train-limit = 10), tested on the first --limit (default
// 3) of --images, every image centre-cropped to --crop (default 96); rows per --depths (8..16) and per --sizes
// (training patches per β at depth 12), accuracy with the unary term alone and with the Potts term, and the top-m
// coverage for each --shortlist m (default 2, 4, 8: how often exact k* is among the m candidates); --out writes
// diagnose.csv, diagnose_depth.png (Fig. 5.5) and diagnose_training_size.png (Fig. 5.6).
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include "cli_common.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/diagnose_epll_index.h"
#include "mrf3d/restore/epll_deblur.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/write_line_plot.h"
#include "restore_cli_common.h"

namespace mrf3d::cli {

namespace {

namespace fs = std::filesystem;

// Files of `dir` whose extension (lower case) is one of `extensions`, sorted by name.
std::vector<fs::path> list_files(const fs::path& dir, const std::vector<std::string>& extensions,
                                 const std::string& what) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string(), "", "not a folder of " + what);
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (std::find(extensions.begin(), extensions.end(), ext) != extensions.end()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(dir.string(), "", "holds no " + what);
  return files;
}

Eigen::MatrixXf clamp01(const Eigen::MatrixXf& m) { return m.cwiseMax(0.0f).cwiseMin(1.0f); }

// One figure of one method on one case.
struct Figure {
  double psnr = 0, ssim = 0, seconds = 0;
};

// One degraded input and every method's figures on it.
struct Case {
  std::size_t image = 0;          // index into the image list
  double sigma = 0;               // noise σ on the 0–255 scale
  int kernel = -1;                // index into the kernel list, −1 for denoising
  Figure input;                   // the degraded input itself (seconds 0)
  std::vector<Figure> by_method;  // in --methods order
};

// Centre crop to at most crop×crop (0: unchanged).
Eigen::MatrixXf centre_crop(Eigen::MatrixXf g, int crop) {
  if (crop <= 0) return g;
  const Eigen::Index h = std::min<Eigen::Index>(g.rows(), crop), w = std::min<Eigen::Index>(g.cols(), crop);
  return Eigen::MatrixXf(g.block((g.rows() - h) / 2, (g.cols() - w) / 2, h, w));
}

std::vector<Eigen::MatrixXf> load_grey_folder(const fs::path& dir, int limit, int crop) {
  std::vector<fs::path> files =
      list_files(dir, {".png", ".jpg", ".jpeg", ".pgm", ".ppm"}, "images (.png, .jpg, .pgm, .ppm)");
  if (limit > 0 && std::size_t(limit) < files.size()) files.resize(std::size_t(limit));
  std::vector<Eigen::MatrixXf> out;
  for (const fs::path& f : files) out.push_back(centre_crop(to_grey_image(read_color_image(f)), crop));
  return out;
}

// --diagnose: the accuracy table of diagnose_epll_index as JSON, CSV and two PNG plots.
template <class Args>
int run_diagnose(const Args& a, const CommonOptions& common) {
  if (a.depths.empty() && a.sizes.empty()) throw UsageError("--diagnose: no --depths and no --sizes");
  for (int dpt : a.depths)
    if (dpt < 1 || dpt > 40) throw UsageError("--depths: " + std::to_string(dpt) + " is not in 1..40");
  for (std::size_t n : a.sizes)
    if (n == 0) throw UsageError("--sizes: 0 training patches");
  const double sigma = a.sigmas.empty() ? 25.0 : a.sigmas.front();
  if (!(sigma > 0) || !std::isfinite(sigma))
    throw InputError("--sigma", "", "noise level must be a positive number, got " + std::to_string(sigma));
  const GaussianMixture prior = read_gaussian_mixture(a.prior);
  fs::path train_dir = a.train_images;
  if (train_dir.empty()) {
    const char* data = std::getenv("MRF3D_DATA");
    if (data == nullptr) throw UsageError("--train-images DIR is needed (or set MRF3D_DATA)");
    train_dir = fs::path(data) / "images" / "train400";
  }
  const int crop = a.crop > 0 ? a.crop : 96;
  const std::vector<Eigen::MatrixXf> train = load_grey_folder(train_dir, a.train_limit, crop);
  const std::vector<Eigen::MatrixXf> test = load_grey_folder(a.images, a.limit > 0 ? a.limit : 3, crop);
  EpllIndexDiagnosis opt;
  opt.sigma = sigma / 255.0;
  opt.depths = a.depths;
  opt.training_sizes = a.sizes;
  opt.patches_per_tree = a.patches_per_tree;
  opt.training.tree.optimize_threshold = a.optimize_threshold;
  opt.search = a.search;
  opt.shortlist_sizes = a.shortlists;
  opt.seed = common.seed;
  const auto t0 = std::chrono::steady_clock::now();
  const EpllIndexDiagnosisTable table =
      naming_input(a.prior, [&] { return diagnose_epll_index(prior, train, test, opt); });
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& row : table.rows) {
    nlohmann::json cu, cp;
    for (std::size_t c = 0; c < a.shortlists.size(); ++c) {
      cu[std::to_string(a.shortlists[c])] = row.coverage_unary[c];
      cp[std::to_string(a.shortlists[c])] = row.coverage_pairwise[c];
    }
    rows.push_back({{"depth", row.depth},
                    {"training_patches_per_beta", row.training_patches},
                    {"accuracy_unary", row.accuracy_unary},
                    {"accuracy_pairwise", row.accuracy_pairwise},
                    {"coverage_unary_top_m", cu},
                    {"coverage_pairwise_top_m", cp}});
  }
  nlohmann::json json{{"diagnose", true},
                      {"prior", a.prior},
                      {"components", prior.size()},
                      {"sigma", sigma},
                      {"train_images", train_dir.string()},
                      {"train_count", train.size()},
                      {"test_images", a.images},
                      {"test_count", test.size()},
                      {"crop", crop},
                      {"optimize_threshold", a.optimize_threshold},
                      {"test_patches", table.test_patches},
                      {"shortlist_sizes", a.shortlists},
                      {"seconds", secs},
                      {"rows", rows}};
  if (!a.out.empty()) {
    const fs::path out = a.out;
    std::error_code ec;
    fs::create_directories(out, ec);
    if (!fs::is_directory(out)) throw InputError(out.string(), "", "cannot create the output folder");
    std::ostringstream csv;
    csv.precision(6);
    csv << "row,depth,training_patches_per_beta,accuracy_unary,accuracy_pairwise";
    for (int m : a.shortlists) csv << ",coverage_unary_top" << m << ",coverage_pairwise_top" << m;
    csv << "\n";
    for (std::size_t i = 0; i < table.rows.size(); ++i) {
      const auto& row = table.rows[i];
      csv << (i < a.depths.size() ? "depth" : "size") << "," << row.depth << "," << row.training_patches << ","
          << row.accuracy_unary << "," << row.accuracy_pairwise;
      for (std::size_t c = 0; c < a.shortlists.size(); ++c)
        csv << "," << row.coverage_unary[c] << "," << row.coverage_pairwise[c];
      csv << "\n";
    }
    write_file_atomically(out / "diagnose.csv", [&](const fs::path& tmp) {
      std::ofstream f(tmp, std::ios::binary);
      f << csv.str();
      if (!f) throw Error("cannot write " + tmp.string());
    });
    json["csv"] = (out / "diagnose.csv").string();
    // Depth rows (Fig. 5.5) and size rows (Fig. 5.6), unary and pairwise each.
    const auto plot = [&](std::size_t begin, std::size_t end, bool by_size, const fs::path& file) {
      // Top-1 (unary, pairwise), then per shortlist size m the top-m coverage (unary, pairwise).
      std::vector<PlotSeries> series{{"unary (leaf top-1)", {}, {}}, {"unary + Potts pairwise (top-1)", {}, {}}};
      for (int m : a.shortlists) {
        series.push_back({"unary top-" + std::to_string(m), {}, {}});
        series.push_back({"unary + Potts top-" + std::to_string(m), {}, {}});
      }
      for (std::size_t i = begin; i < end; ++i) {
        const auto& row = table.rows[i];
        const double x = by_size ? double(row.training_patches) : double(row.depth);
        std::vector<double> y{row.accuracy_unary, row.accuracy_pairwise};
        for (std::size_t c = 0; c < a.shortlists.size(); ++c) {
          y.push_back(row.coverage_unary[c]);
          y.push_back(row.coverage_pairwise[c]);
        }
        for (std::size_t j = 0; j < series.size(); ++j) {
          series[j].x.push_back(x);
          series[j].y.push_back(100 * y[j]);
        }
      }
      PlotOptions po;
      std::ostringstream title;
      title << "Index vs brute force, K = " << prior.size() << ", sigma = " << sigma;
      po.title = title.str();
      po.x_label = by_size ? "training patches per beta" : "tree depth";
      po.y_label = "exact k* identified / among the top m (%)";
      po.y_min = 0;
      po.y_max = 100;
      po.markers = true;
      write_line_plot(file, series, po);
    };
    if (!a.depths.empty()) {
      plot(0, a.depths.size(), false, out / "diagnose_depth.png");
      json["plot_depth"] = (out / "diagnose_depth.png").string();
    }
    if (!a.sizes.empty()) {
      plot(a.depths.size(), table.rows.size(), true, out / "diagnose_training_size.png");
      json["plot_training_size"] = (out / "diagnose_training_size.png").string();
    }
  }
  print_result(common, json);
  return 0;
}

}  // namespace

void register_eval_restore(Registration r) {
  struct Args {
    std::string task = "denoise", images, prior, kernels, out, index;
    std::vector<double> sigmas;
    std::vector<std::string> methods{"exact"};
    int limit = 0, kernel_limit = 0, crop = 0, cg_iterations = 20;
    // --diagnose
    bool diagnose = false, optimize_threshold = true;
    std::string train_images;
    std::vector<int> depths{8, 9, 10, 11, 12, 13, 14, 15, 16};
    std::vector<std::size_t> sizes{5000, 20000, 50000};
    std::size_t patches_per_tree = 50000;
    int train_limit = 10;
    EpllIndexSearch search;          // indexed methods
    std::vector<int> shortlists{8};  // indexed-shortlist: m per run (denoising default kDefaultEpllDenoiseShortlist);
                                     // --diagnose: the top-m coverage columns
    std::vector<int> rescore_ranks;  // indexed-shortlist: flat-tail rank r per run (0 = exact; empty = the default)
    std::vector<int> zstep_ranks;    // indexed methods, denoising: flat-tail Wiener rank per run (empty = the default)
    std::vector<std::string> patch_strides;  // indexed methods, denoising: S or SYxSX per run (empty: the default,
                                             // kDefaultEpllDenoisePatchStride for indexed-shortlist, else 1)
    int full_scan_iterations = kDefaultEpllDenoiseFullScanIterations;  // indexed-shortlist, denoising: the other
    int previous_radius = kDefaultEpllDenoisePreviousRadius;           // candidate sources (IndexedEpllOptions)
  };
  auto args = std::make_shared<Args>();
  CLI::App& eval = command_group(r.root, "eval", "Measured evaluations on public data");
  CLI::App* sub = eval.add_subcommand("restore", "EPLL denoising / deblurring: PSNR, SSIM and time per method");
  sub->add_option("--task", args->task, "denoise or deblur")->check(CLI::IsMember({"denoise", "deblur"}));
  sub->add_option("--images", args->images, "Folder of ground-truth images (PNG, JPEG, PGM, PPM)")->required();
  sub->add_option("--sigma", args->sigmas,
                  "Noise levels on the 0-255 scale, comma-separated (default 15,25,50 for denoise, 2.55 for deblur)")
      ->delimiter(',');
  sub->add_option("--methods", args->methods, "EPLL methods, comma-separated (default exact)")->delimiter(',');
  sub->add_option("--prior", args->prior, "GMM patch prior (.gmm, from mrf3d gmm train)")->required();
  sub->add_option("--index", args->index, "EPLL index of the indexed methods (default: beside the prior)");
  sub->add_option("--limit", args->limit, "Use only the first N images (0 = all)")->check(CLI::NonNegativeNumber);
  sub->add_option("--kernels", args->kernels,
                  "Deblurring: folder of kernel .txt files (default $MRF3D_DATA/images/kernels_levin09)");
  sub->add_option("--kernel-limit", args->kernel_limit, "Deblurring: use only the first N kernels (0 = all)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--crop", args->crop, "Centre-crop every image to at most SxS (0 = whole images)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--cg-iterations", args->cg_iterations,
                  "Deblurring: CG iterations after each FFT x-step (default 20)")
      ->check(CLI::Range(0, 10000));
  sub->add_option("--out", args->out, "Folder for restore.csv and restore_psnr.png (--diagnose: diagnose.csv, plots)");
  add_index_search_options(*sub, args->search);
  add_shortlist_source_options(*sub, args->full_scan_iterations, args->previous_radius);
  auto* shortlist_opt =
      sub->add_option("--shortlist", args->shortlists,
                      "indexed-shortlist: candidates m per patch rescored exactly, comma-separated for one run each "
                      "(default 40 — at most K — for denoising, then on a stride-4 grid unless --patch-stride is "
                      "given; 8 for deblurring); --diagnose: the m of the top-m coverage columns "
                      "(default 2,4,8)")
          ->delimiter(',')
          ->check(CLI::Range(1, 100000));
  sub->add_option("--rescore-rank", args->rescore_ranks,
                  "indexed-shortlist: flat-tail rescoring with r exact eigen-directions per component, comma-separated "
                  "for one run each per m (0 = exact rescoring; default 8 for denoising, 0 for deblurring)")
      ->delimiter(',')
      ->check(CLI::Range(0, 100000));
  sub->add_option("--zstep-rank", args->zstep_ranks,
                  "indexed methods, denoising: flat-tail Wiener z-step with r exact eigen-directions per component, "
                  "comma-separated for one run each (0 = the full filter; default 0)")
      ->delimiter(',')
      ->check(CLI::Range(0, 100000));
  sub->add_option(
         "--patch-stride", args->patch_strides,
         "indexed methods, denoising: patch sub-sampling S or SYxSX (rows x columns), comma-separated for "
         "one run each (1 = every patch; default 4 for indexed-shortlist with the default --shortlist, else 1)")
      ->delimiter(',');
  sub->add_flag("--diagnose", args->diagnose,
                "Instead: index accuracy vs brute force per tree depth and training size (seed Figs. 5.5, 5.6) at the "
                "first --sigma (default 25); --images are the test images");
  sub->add_option("--train-images", args->train_images,
                  "--diagnose: clean training images (default $MRF3D_DATA/images/train400)");
  sub->add_option("--train-limit", args->train_limit, "--diagnose: training images used (0 = all; default 10)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--depths", args->depths, "--diagnose: tree depths (default 8..16)")->delimiter(',');
  sub->add_option("--sizes", args->sizes,
                  "--diagnose: training patches per beta of the size rows (default 5000,20000,50000)")
      ->delimiter(',');
  sub->add_option("--patches-per-tree", args->patches_per_tree,
                  "--diagnose: training patches per beta of the depth rows")
      ->check(CLI::PositiveNumber);
  sub->add_option("--optimize-threshold", args->optimize_threshold,
                  "--diagnose: exact offset sweep per split direction (default true)");
  add_common_options(*sub, r.common);
  sub->callback([args, shortlist_opt, &run = r.run, &common = r.common] {
    run = [args, shortlist_opt, &common] {
      if (args->diagnose) {
        if (shortlist_opt->count() == 0) args->shortlists = {2, 4, 8};
        return run_diagnose(*args, common);
      }
      const bool deblur = args->task == "deblur";
      std::vector<double> sigmas = args->sigmas;
      if (sigmas.empty()) sigmas = deblur ? std::vector<double>{2.55} : std::vector<double>{15, 25, 50};
      for (double s : sigmas)
        if (!(s > 0) || !std::isfinite(s))
          throw InputError("--sigma", "", "noise level must be a positive number, got " + std::to_string(s));
      if (args->methods.empty()) throw UsageError("--methods: no method given");
      for (const std::string& m : args->methods) find_epll_method(m);
      if (args->crop != 0 && args->crop < 11) throw UsageError("--crop must be 0 or at least 11");

      const GaussianMixture prior = read_gaussian_mixture(args->prior);
      const int p = static_cast<int>(std::lround(std::sqrt(double(prior.dim()))));
      // Denoising without --shortlist: the default configuration, m = kDefaultEpllDenoiseShortlist (at most K) on a
      // stride-kDefaultEpllDenoisePatchStride grid unless --patch-stride says otherwise.
      const bool default_shortlist = shortlist_opt->count() == 0 && !deblur;
      if (default_shortlist) args->shortlists = {default_epll_denoise_shortlist(prior.size())};
      // One path per method: its selector in the deblurring loop, its denoiser for denoising.
      std::vector<EpllComponentSelector> selectors;
      std::vector<EpllDenoiser> denoisers;
      // "indexed-shortlist" runs once per --shortlist m (labelled "indexed-shortlist-m<M>" when several).
      // and per --rescore-rank r ("-r<R>" where a rank other than 0 runs, e.g. the denoising default 8).
      if (args->shortlists.empty()) throw UsageError("--shortlist: no size given");
      const int default_rank = deblur ? 0 : kDefaultEpllRescoreRank;
      if (args->rescore_ranks.empty()) args->rescore_ranks = {default_rank};
      const bool rank_labels = args->rescore_ranks.size() > 1 || args->rescore_ranks[0] != 0;
      // Indexed methods (denoising) run once per --zstep-rank r, labelled "-z<R>" where a rank other than 0 runs.
      if (args->zstep_ranks.empty()) args->zstep_ranks = {0};
      if (deblur && (args->zstep_ranks.size() > 1 || args->zstep_ranks[0] != 0))
        throw UsageError("--zstep-rank: denoising only");
      const bool zstep_labels = args->zstep_ranks.size() > 1 || args->zstep_ranks[0] != 0;
      // ... and once per --patch-stride ("-s<S>" where a stride other than 1 runs).
      // Not given: the denoising default for indexed-shortlist, every patch for the other methods (no label).
      const bool default_stride = args->patch_strides.empty();
      if (default_stride) args->patch_strides = {"1"};
      std::vector<std::pair<int, int>> strides;
      for (const std::string& t : args->patch_strides) {
        int sy = 1, sx = 1;
        parse_patch_stride(t, sy, sx);
        strides.emplace_back(sy, sx);
      }
      if (deblur && (strides.size() > 1 || strides[0] != std::pair<int, int>{1, 1}))
        throw UsageError("--patch-stride: denoising only");
      const bool stride_labels = strides.size() > 1 || strides[0] != std::pair<int, int>{1, 1};
      const auto stride_of = [&](const std::string& m, std::size_t pi) {
        if (default_stride && default_shortlist && m == "indexed-shortlist")
          return std::pair<int, int>{kDefaultEpllDenoisePatchStride, kDefaultEpllDenoisePatchStride};
        return strides[pi];
      };
      std::vector<std::string> labels;
      for (const std::string& m : args->methods) {
        const bool per_m = m == "indexed-shortlist", per_z = m.rfind("indexed", 0) == 0;
        for (std::size_t si = 0; si < (per_m ? args->shortlists.size() : 1); ++si)
          for (std::size_t ri = 0; ri < (per_m ? args->rescore_ranks.size() : 1); ++ri)
            for (std::size_t zi = 0; zi < (per_z ? args->zstep_ranks.size() : 1); ++zi)
              for (std::size_t pi = 0; pi < (per_z ? strides.size() : 1); ++pi) {
                const EpllMethodContext context{
                    .prior = &prior,
                    .prior_path = args->prior,
                    .task = deblur ? EpllTask::kDeblur : EpllTask::kDenoise,
                    .index_path = args->index,
                    .search = args->search,
                    .shortlist = args->shortlists[si],
                    .rescore_rank = per_m ? args->rescore_ranks[ri] : 0,
                    .zstep_rank = per_z ? args->zstep_ranks[zi] : 0,
                    .patch_stride_y = per_z ? stride_of(m, pi).first : 1,
                    .patch_stride_x = per_z ? stride_of(m, pi).second : 1,
                    .full_scan_iterations = per_m && !deblur ? args->full_scan_iterations : 0,
                    .previous_label_radius = per_m && !deblur ? args->previous_radius : -1};
                std::string label = m;
                if (per_m && args->shortlists.size() > 1) label += "-m" + std::to_string(args->shortlists[si]);
                if (per_m && rank_labels) label += "-r" + std::to_string(args->rescore_ranks[ri]);
                if (per_z && zstep_labels) label += "-z" + std::to_string(args->zstep_ranks[zi]);
                if (per_z && stride_labels) label += "-s" + args->patch_strides[pi];
                labels.push_back(label);
                if (deblur)
                  selectors.push_back(make_epll_selector(m, context));
                else
                  denoisers.push_back(make_epll_denoiser(m, context));
              }
      }

      // Ground truth.
      std::vector<fs::path> files =
          list_files(args->images, {".png", ".jpg", ".jpeg", ".pgm", ".ppm"}, "images (.png, .jpg, .pgm, .ppm)");
      if (args->limit > 0 && std::size_t(args->limit) < files.size()) files.resize(std::size_t(args->limit));
      std::vector<Eigen::MatrixXf> clean;
      for (const fs::path& f : files) {
        Eigen::MatrixXf g = to_grey_image(read_color_image(f));
        if (args->crop > 0) {
          const Eigen::Index h = std::min<Eigen::Index>(g.rows(), args->crop),
                             w = std::min<Eigen::Index>(g.cols(), args->crop);
          g = Eigen::MatrixXf(g.block((g.rows() - h) / 2, (g.cols() - w) / 2, h, w));
        }
        if (g.rows() < std::max(11, p) || g.cols() < std::max(11, p))
          throw InputError(f.string(), "",
                           "image " + std::to_string(g.cols()) + "x" + std::to_string(g.rows()) +
                               " is smaller than 11x11 (SSIM window) or the prior's patch");
        clean.push_back(std::move(g));
      }

      // Kernels (deblurring).
      std::vector<BlurKernel> kernels;
      std::vector<std::string> kernel_names;
      if (deblur) {
        fs::path dir = args->kernels;
        if (dir.empty()) {
          const char* data = std::getenv("MRF3D_DATA");
          if (data == nullptr) throw UsageError("--kernels DIR is needed (or set MRF3D_DATA)");
          dir = fs::path(data) / "images" / "kernels_levin09";
        }
        std::vector<fs::path> kfiles = list_files(dir, {".txt"}, "kernels (.txt)");
        if (args->kernel_limit > 0 && std::size_t(args->kernel_limit) < kfiles.size())
          kfiles.resize(std::size_t(args->kernel_limit));
        for (const fs::path& f : kfiles) {
          kernels.push_back(read_blur_kernel(f));
          kernel_names.push_back(f.filename().string());
          for (std::size_t i = 0; i < clean.size(); ++i)
            if (kernels.back().weights.rows() > clean[i].rows() || kernels.back().weights.cols() > clean[i].cols())
              throw InputError(f.string(), "", "the kernel is larger than image " + files[i].string());
        }
      }

      // Cases: image × σ × kernel.
      std::vector<Case> cases;
      const int n_kernels = deblur ? int(kernels.size()) : 1;
      for (std::size_t i = 0; i < clean.size(); ++i)
        for (double s : sigmas)
          for (int k = 0; k < n_kernels; ++k) cases.push_back({i, s, deblur ? k : -1, {}, {}});
      const std::size_t n_methods = labels.size();
      {
        ProgressBar bar("eval restore", cases.size() * n_methods);
        for (std::size_t c = 0; c < cases.size(); ++c) {
          Case& cs = cases[c];
          const Eigen::MatrixXf& truth = clean[cs.image];
          const float sigma = float(cs.sigma / 255.0);
          // Case index in the full nesting (independent of --limit).
          const std::uint64_t index =
              (std::uint64_t(cs.image) * sigmas.size() +
               std::uint64_t(std::find(sigmas.begin(), sigmas.end(), cs.sigma) - sigmas.begin())) *
                  std::uint64_t(n_kernels) +
              std::uint64_t(std::max(cs.kernel, 0));
          Rng rng = derive_rng(common.seed, index);
          std::normal_distribution<float> noise(0.0f, sigma);
          Eigen::MatrixXf degraded = deblur ? blur_image(truth, kernels[std::size_t(cs.kernel)]) : truth;
          for (Eigen::Index j = 0; j < degraded.size(); ++j) degraded(j) += noise(rng);
          cs.input = {compute_psnr(truth, clamp01(degraded)), compute_ssim(truth, clamp01(degraded)), 0.0};
          for (std::size_t m = 0; m < n_methods; ++m) {
            const auto t0 = std::chrono::steady_clock::now();
            Eigen::MatrixXf result = naming_input(files[cs.image].string(), [&] {
              if (deblur) {
                EpllOptions o = epll_deblur_options();
                o.select_components = selectors[m];
                return epll_deblur(degraded, kernels[std::size_t(cs.kernel)], sigma, prior, o,
                                   {.cg_iterations = args->cg_iterations});
              }
              return denoisers[m](degraded, sigma, EpllOptions{}, nullptr);
            });
            const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            result = clamp01(result);
            cs.by_method.push_back({compute_psnr(truth, result), compute_ssim(truth, result), secs});
            bar.advance();
          }
        }
      }

      // JSON: cases and means per (σ, method).
      nlohmann::json jcases = nlohmann::json::array();
      for (const Case& cs : cases) {
        nlohmann::json res;
        for (std::size_t m = 0; m < n_methods; ++m)
          res[labels[m]] = {
              {"psnr", cs.by_method[m].psnr}, {"ssim", cs.by_method[m].ssim}, {"seconds", cs.by_method[m].seconds}};
        jcases.push_back({{"image", files[cs.image].filename().string()},
                          {"sigma", cs.sigma},
                          {"kernel", cs.kernel >= 0 ? nlohmann::json(kernel_names[std::size_t(cs.kernel)])
                                                    : nlohmann::json(nullptr)},
                          {"psnr_input", cs.input.psnr},
                          {"ssim_input", cs.input.ssim},
                          {"methods", res}});
      }
      const auto exact_it = std::find(labels.begin(), labels.end(), "exact");
      nlohmann::json means = nlohmann::json::array();
      for (double s : sigmas) {
        std::vector<Figure> sum(n_methods);
        Figure input;
        int n = 0;
        for (const Case& cs : cases) {
          if (cs.sigma != s) continue;
          ++n;
          input.psnr += cs.input.psnr;
          input.ssim += cs.input.ssim;
          for (std::size_t m = 0; m < n_methods; ++m) {
            sum[m].psnr += cs.by_method[m].psnr;
            sum[m].ssim += cs.by_method[m].ssim;
            sum[m].seconds += cs.by_method[m].seconds;
          }
        }
        nlohmann::json per_method;
        for (std::size_t m = 0; m < n_methods; ++m) {
          nlohmann::json j{{"psnr", sum[m].psnr / n}, {"ssim", sum[m].ssim / n}, {"seconds", sum[m].seconds / n}};
          if (exact_it != labels.end() && labels[m] != "exact") {
            const std::size_t e = std::size_t(exact_it - labels.begin());
            j["speedup_vs_exact"] = sum[e].seconds / std::max(sum[m].seconds, 1e-12);
            j["psnr_loss_vs_exact_db"] = (sum[e].psnr - sum[m].psnr) / n;
          }
          per_method[labels[m]] = j;
        }
        means.push_back({{"sigma", s},
                         {"cases", n},
                         {"psnr_input", input.psnr / n},
                         {"ssim_input", input.ssim / n},
                         {"methods", per_method}});
      }
      nlohmann::json json{{"task", args->task},     {"images_dir", args->images},
                          {"images", files.size()}, {"crop", args->crop},
                          {"prior", args->prior},   {"components", prior.size()},
                          {"sigmas", sigmas},       {"methods", labels},
                          {"seed", common.seed},    {"mean", means},
                          {"cases", jcases}};
      if (deblur) {
        json["kernels"] = kernel_names;
        json["cg_iterations"] = args->cg_iterations;
      }

      if (!args->out.empty()) {
        const fs::path out = args->out;
        std::error_code ec;
        fs::create_directories(out, ec);
        if (!fs::is_directory(out)) throw InputError(out.string(), "", "cannot create the output folder");
        std::ostringstream csv;
        csv.precision(6);
        csv << "image,sigma,kernel,method,psnr,ssim,seconds\n";
        for (const Case& cs : cases) {
          std::ostringstream pre;
          pre << files[cs.image].filename().string() << "," << cs.sigma << ","
              << (cs.kernel >= 0 ? kernel_names[std::size_t(cs.kernel)] : std::string()) << ",";
          const std::string prefix = pre.str();
          csv << prefix << "input," << cs.input.psnr << "," << cs.input.ssim << ",0\n";
          for (std::size_t m = 0; m < n_methods; ++m)
            csv << prefix << labels[m] << "," << cs.by_method[m].psnr << "," << cs.by_method[m].ssim << ","
                << cs.by_method[m].seconds << "\n";
        }
        write_file_atomically(out / "restore.csv", [&](const fs::path& tmp) {
          std::ofstream f(tmp, std::ios::binary);
          f << csv.str();
          if (!f) throw Error("cannot write " + tmp.string());
        });
        // PSNR per image (mean over kernels) per method and σ; the degraded input as a reference series.
        std::vector<PlotSeries> series;
        for (double s : sigmas)
          for (std::size_t m = 0; m <= n_methods; ++m) {
            PlotSeries ps;
            std::ostringstream label;
            label << (m == n_methods ? std::string(deblur ? "blurred" : "noisy") : labels[m]) << " sigma=" << s;
            ps.label = label.str();
            for (std::size_t i = 0; i < clean.size(); ++i) {
              double acc = 0;
              int n = 0;
              for (const Case& cs : cases)
                if (cs.image == i && cs.sigma == s) {
                  acc += m == n_methods ? cs.input.psnr : cs.by_method[m].psnr;
                  ++n;
                }
              ps.x.push_back(double(i + 1));
              ps.y.push_back(acc / n);
            }
            series.push_back(std::move(ps));
          }
        PlotOptions po;
        po.title = std::string(deblur ? "EPLL deblurring" : "EPLL denoising") + ", " + args->images;
        po.x_label = deblur ? "image (PSNR: mean over kernels)" : "image";
        po.y_label = "PSNR (dB)";
        po.markers = true;
        write_line_plot(out / "restore_psnr.png", series, po);
        json["csv"] = (out / "restore.csv").string();
        json["plot"] = (out / "restore_psnr.png").string();
      }
      print_result(common, json);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

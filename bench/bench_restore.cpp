#include "bench_restore.h"

#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/blur_kernel.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/fft_deconvolution.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/guided_filter.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/restore/potts_cost_volume_filter.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"
#include "mrf3d/util/seconds_since.h"

#ifdef MRF3D_HAVE_OPENCV
#include <opencv2/core.hpp>
#include <opencv2/photo.hpp>
#endif

namespace mrf3d::bench {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
// Processor time of the whole process (every thread) since c0: robust to other load on the machine.
double cpu_seconds_since(std::clock_t c0) { return double(std::clock() - c0) / CLOCKS_PER_SEC; }

Eigen::MatrixXf clamp01(const Eigen::MatrixXf& m) { return m.cwiseMax(0.0f).cwiseMin(1.0f); }

Eigen::MatrixXf centre_crop(const Eigen::MatrixXf& g, int crop) {
  if (crop <= 0) return g;
  const Eigen::Index h = std::min<Eigen::Index>(g.rows(), crop), w = std::min<Eigen::Index>(g.cols(), crop);
  return g.block((g.rows() - h) / 2, (g.cols() - w) / 2, h, w);
}

// One benchmarked denoiser: an EPLL method (a selector from the method table) or the OpenCV peer.
struct Denoiser {
  std::string name;                                                               // reported name
  std::function<Eigen::MatrixXf(const Eigen::MatrixXf& noisy, float sigma)> run;  // σ on the [0, 1] scale
};

#ifdef MRF3D_HAVE_OPENCV
Eigen::MatrixXf opencv_nlm(const Eigen::MatrixXf& noisy, float sigma, double h_factor) {
  const int h = static_cast<int>(noisy.rows()), w = static_cast<int>(noisy.cols());
  cv::Mat in(h, w, CV_8UC1), out;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      in.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::lround(std::clamp(noisy(y, x), 0.0f, 1.0f) * 255.0f));
  cv::fastNlMeansDenoising(in, out, static_cast<float>(h_factor * sigma * 255.0), 7, 21);
  Eigen::MatrixXf r(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) r(y, x) = out.at<std::uint8_t>(y, x) / 255.0f;
  return r;
}
#endif

struct Dataset {
  std::string name;                    // "set12", "bsd68"
  std::vector<std::string> files;      // image file names
  std::vector<Eigen::MatrixXf> clean;  // grey, [0, 1]
};

Dataset load(const fs::path& dir, const std::string& name, int limit, int crop) {
  Dataset d;
  d.name = name;
  std::vector<fs::path> files;
  if (!fs::is_directory(dir)) throw Error("restore bench: " + dir.string() + " is not a folder");
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (limit >= 0 && std::size_t(limit) < files.size()) files.resize(std::size_t(limit));
  for (const fs::path& f : files) {
    d.files.push_back(f.filename().string());
    d.clean.push_back(centre_crop(to_grey_image(read_color_image(f)), crop));
  }
  return d;
}

Eigen::MatrixXf noisy_copy(const Eigen::MatrixXf& clean, float sigma, std::uint64_t seed, std::uint64_t index) {
  Rng rng = derive_rng(seed, index);
  std::normal_distribution<float> n(0.0f, sigma);
  Eigen::MatrixXf out = clean;
  for (Eigen::Index i = 0; i < out.size(); ++i) out(i) += n(rng);
  return out;
}

// Random image in [0, 1] (fixed seed).
RowMatrixXf random_image(int h, int w, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  RowMatrixXf m(h, w);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

// Mean CPU milliseconds of `reps` calls of f after one warm-up call.
template <class F>
double cpu_ms(int reps, F&& f) {
  f();
  const std::clock_t c0 = std::clock();
  for (int i = 0; i < reps; ++i) f();
  return 1000.0 * cpu_seconds_since(c0) / reps;
}

// The building blocks on one core: guided filter, Potts cost-volume filter, FFT deconvolution x-step.
nlohmann::json filter_timings(const fs::path& data) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  nlohmann::json guided = nlohmann::json::array(), cost = nlohmann::json::array(), fft = nlohmann::json::array();
  {
    const RowMatrixXf guide = random_image(512, 512, 11), input = random_image(512, 512, 12);
    for (int r = 2; r <= 8; r += 2) {
      const GuidedFilter gf(guide, r, 1e-2f);
      RowMatrixXf out(512, 512);
      guided.push_back({{"size", 512},
                        {"radius", r},
                        {"ms_per_slice_guide_reused", cpu_ms(20, [&] { gf.filter(input, out); })},
                        {"ms_one_shot", cpu_ms(20, [&] { (void)guided_filter(guide, input, r, 1e-2f); })}});
    }
  }
  {
    // 200 labels on a 128×128 grid: four flat quadrants, noisy unary costs (as the Potts filter tests).
    const int n = 128, labels = 200;
    RowMatrixXf guide(n, n), costs(labels, n * n);
    Rng rng(4);
    std::normal_distribution<float> noise(0.0f, 0.5f);
    const float level[4] = {0.1f, 0.4f, 0.7f, 0.95f};
    const int label[4] = {0, 2, 3, labels - 1};
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const int q = (y < n / 2 ? 0 : 2) + (x < n / 2 ? 0 : 1);
        guide(y, x) = level[q];
        for (int l = 0; l < labels; ++l) costs(l, y * n + x) = (l == label[q] ? 0.0f : 1.0f) + noise(rng);
      }
    for (int r : {2, 4})
      cost.push_back({{"size", n}, {"labels", labels}, {"radius", r}, {"ms", cpu_ms(5, [&] {
                                                                         (void)filter_cost_volume(
                                                                             guide, costs,
                                                                             {.radius = r, .epsilon = 1e-2f});
                                                                       })}});
  }
  {
    const BlurKernel k = read_blur_kernel(data / "images" / "kernels_levin09" / "levin09_k1.txt");
    const RowMatrixXf yr = random_image(512, 512, 8);
    const Eigen::MatrixXf y = yr, w = Eigen::MatrixXf::Constant(512, 512, 64.0f);
    for (ImageBoundary b : {ImageBoundary::kCircular, ImageBoundary::kSymmetric})
      fft.push_back({{"size", 512},
                     {"kernel", "levin09_k1"},
                     {"boundary", b == ImageBoundary::kCircular ? "circular" : "symmetric (padded)"},
                     {"ms", cpu_ms(10, [&] { (void)fft_deconvolve_step(y, k, y, w, 1.0f, 0.01f, {.boundary = b}); })}});
  }
  return {{"threads", 1}, {"guided_filter", guided}, {"potts_cost_volume_filter", cost}, {"fft_deconvolution", fft}};
}

}  // namespace

int run_restore_bench(const RestoreBenchOptions& o) {
  if (o.filters) {
    fs::path data = o.data;
    if (data.empty())
      data = std::getenv("MRF3D_DATA") != nullptr ? fs::path(std::getenv("MRF3D_DATA"))
                                                  : fs::path(MRF3D_BENCH_SOURCE_DIR) / ".." / "shared" / "data";
    const nlohmann::json f = filter_timings(data);
    if (o.json) {
      std::cout << nlohmann::json{{"filters", f}}.dump(2) << "\n";
      return 0;
    }
    for (const auto& g : f["guided_filter"])
      std::printf("guided filter 512x512 r=%d: %.2f ms per slice (guide reused), %.2f ms one-shot (CPU, 1 thread)\n",
                  g["radius"].get<int>(), g["ms_per_slice_guide_reused"].get<double>(), g["ms_one_shot"].get<double>());
    for (const auto& c : f["potts_cost_volume_filter"])
      std::printf("cost-volume filter L=200 128x128 r=%d: %.2f ms\n", c["radius"].get<int>(), c["ms"].get<double>());
    for (const auto& c : f["fft_deconvolution"])
      std::printf("fft x-step 512x512 %s: %.2f ms\n", c["boundary"].get<std::string>().c_str(), c["ms"].get<double>());
    return 0;
  }
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
#ifdef MRF3D_HAVE_OPENCV
  if (o.threads > 0) cv::setNumThreads(o.threads);
#endif
  std::string prior_path = o.prior;
  if (prior_path.empty() && std::getenv("MRF3D_PRIOR") != nullptr) prior_path = std::getenv("MRF3D_PRIOR");
  if (prior_path.empty()) throw Error("restore bench: give --prior P.gmm (or set MRF3D_PRIOR)");
  fs::path data = o.data;
  if (data.empty())
    data = std::getenv("MRF3D_DATA") != nullptr ? fs::path(std::getenv("MRF3D_DATA"))
                                                : fs::path(MRF3D_BENCH_SOURCE_DIR) / ".." / "shared" / "data";
  const GaussianMixture prior = read_gaussian_mixture(prior_path);

  // The methods, each with fresh per-β caches (the one-core run below gets its own, so that its time includes the
  // stage preparation a single image pays).
  const auto make_denoisers = [&] {
    std::vector<Denoiser> made;
    for (const std::string& m : o.methods) {
      const EpllDenoiser run =
          make_epll_denoiser(m, {.prior = &prior,
                                 .prior_path = prior_path,
                                 .task = EpllTask::kDenoise,
                                 .index_path = {},
                                 .search = {},
                                 .shortlist = default_epll_denoise_shortlist(prior.size()),
                                 .rescore_rank = kDefaultEpllRescoreRank,
                                 .zstep_rank = 0,
                                 .patch_stride_y = m == "indexed-shortlist" ? kDefaultEpllDenoisePatchStride : 1,
                                 .patch_stride_x = m == "indexed-shortlist" ? kDefaultEpllDenoisePatchStride : 1,
                                 .full_scan_iterations = kDefaultEpllDenoiseFullScanIterations,
                                 .previous_label_radius = kDefaultEpllDenoisePreviousRadius});
      made.push_back(
          {"epll_" + m, [run](const Eigen::MatrixXf& y, float s) { return run(y, s, EpllOptions{}, nullptr); }});
    }
#ifdef MRF3D_HAVE_OPENCV
    made.push_back(
        {"opencv_nlm", [h = o.nlm_h_factor](const Eigen::MatrixXf& y, float s) { return opencv_nlm(y, s, h); }});
#endif
    return made;
  };
  const std::vector<Denoiser> denoisers = make_denoisers();
  const bool have_opencv =
#ifdef MRF3D_HAVE_OPENCV
      true;
#else
      false;
#endif
  const std::string exact = "epll_exact";

  std::vector<Dataset> sets;
  sets.push_back(load(data / "images" / "set12", "set12", o.set12_images, o.crop));
  sets.push_back(load(data / "images" / "bsd68", "bsd68", o.bsd68_images, o.crop));

  nlohmann::json jsets = nlohmann::json::array();
  for (const Dataset& d : sets) {
    if (d.clean.empty()) continue;
    nlohmann::json per_sigma = nlohmann::json::array();
    for (std::size_t si = 0; si < o.sigmas.size(); ++si) {
      const float sigma = float(o.sigmas[si] / 255.0);
      std::vector<double> psnr(denoisers.size(), 0), ssim(denoisers.size(), 0), secs(denoisers.size(), 0),
          cpu(denoisers.size(), 0);
      double psnr_noisy = 0;
      for (std::size_t i = 0; i < d.clean.size(); ++i) {
        const Eigen::MatrixXf noisy = noisy_copy(d.clean[i], sigma, o.seed, i * o.sigmas.size() + si);
        psnr_noisy += compute_psnr(d.clean[i], clamp01(noisy));
        for (std::size_t m = 0; m < denoisers.size(); ++m) {
          const auto t0 = Clock::now();
          const std::clock_t c0 = std::clock();
          const Eigen::MatrixXf out = clamp01(denoisers[m].run(noisy, sigma));
          secs[m] += seconds_since(t0);
          cpu[m] += cpu_seconds_since(c0);
          psnr[m] += compute_psnr(d.clean[i], out);
          ssim[m] += compute_ssim(d.clean[i], out);
        }
      }
      const double n = double(d.clean.size());
      nlohmann::json methods, ratios;
      std::size_t e = denoisers.size();
      for (std::size_t m = 0; m < denoisers.size(); ++m)
        if (denoisers[m].name == exact) e = m;
      for (std::size_t m = 0; m < denoisers.size(); ++m) {
        methods[denoisers[m].name] = {
            {"psnr", psnr[m] / n}, {"ssim", ssim[m] / n}, {"seconds", secs[m] / n}, {"cpu_seconds", cpu[m] / n}};
        if (e < denoisers.size() && m != e)
          ratios[denoisers[m].name] = {{"speedup_vs_exact", secs[e] / std::max(secs[m], 1e-12)},
                                       {"cpu_speedup_vs_exact", cpu[e] / std::max(cpu[m], 1e-12)},
                                       {"psnr_minus_exact_db", (psnr[m] - psnr[e]) / n}};
      }
      if (!have_opencv) methods["opencv_nlm"] = nullptr;
      per_sigma.push_back(
          {{"sigma", o.sigmas[si]}, {"psnr_noisy", psnr_noisy / n}, {"methods", methods}, {"ratios", ratios}});
    }
    // Over all σ: the mean PSNR difference and the ratio of total times (the speed-up of the whole run).
    nlohmann::json summary;
    for (const Denoiser& dn : denoisers) {
      if (dn.name == exact) continue;
      double diff = 0, secs_m = 0, secs_e = 0, cpu_m = 0, cpu_e = 0;
      bool have = true;
      for (const auto& s : per_sigma) {
        if (!s["ratios"].contains(dn.name) || s["methods"][dn.name].is_null()) {
          have = false;
          break;
        }
        diff += s["ratios"][dn.name]["psnr_minus_exact_db"].get<double>();
        secs_m += s["methods"][dn.name]["seconds"].get<double>();
        cpu_m += s["methods"][dn.name]["cpu_seconds"].get<double>();
        secs_e += s["methods"][exact]["seconds"].get<double>();
        cpu_e += s["methods"][exact]["cpu_seconds"].get<double>();
      }
      if (have && !per_sigma.empty())
        summary[dn.name] = {{"psnr_minus_exact_db", diff / double(per_sigma.size())},
                            {"speedup_vs_exact", secs_e / std::max(secs_m, 1e-12)},
                            {"cpu_speedup_vs_exact", cpu_e / std::max(cpu_m, 1e-12)}};
    }
    jsets.push_back({{"name", d.name}, {"images", d.files}, {"per_sigma", per_sigma}, {"over_all_sigmas", summary}});
  }

  // One 512×512 grey image (centre of Set12 08.png) at σ = 25 on one core.
  nlohmann::json one_core = nullptr;
  if (o.one_core_size > 0) {
    const Eigen::MatrixXf clean =
        centre_crop(to_grey_image(read_color_image(data / "images" / "set12" / "08.png")), o.one_core_size);
    const float sigma = 25.0f / 255.0f;
    const Eigen::MatrixXf noisy = noisy_copy(clean, sigma, o.seed, 999983);
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
#ifdef MRF3D_HAVE_OPENCV
    const int cv_threads = cv::getNumThreads();
    cv::setNumThreads(1);
#endif
    nlohmann::json methods;
    for (const Denoiser& dn : make_denoisers()) {  // fresh caches: the stage preparation counts
      const auto t0 = Clock::now();
      const std::clock_t c0 = std::clock();
      const Eigen::MatrixXf out = clamp01(dn.run(noisy, sigma));
      methods[dn.name] = {
          {"seconds", seconds_since(t0)}, {"cpu_seconds", cpu_seconds_since(c0)}, {"psnr", compute_psnr(clean, out)}};
    }
#ifdef MRF3D_HAVE_OPENCV
    cv::setNumThreads(cv_threads);
#endif
    one_core = {
        {"image", "set12/08.png"}, {"width", clean.cols()}, {"height", clean.rows()}, {"sigma", 25}, {"threads", 1},
        {"methods", methods}};
  }

  nlohmann::json result{{"prior", prior_path},
                        {"components", prior.size()},
                        {"sigmas", o.sigmas},
                        {"crop", o.crop},
                        {"threads", o.threads > 0 ? o.threads : tbb::info::default_concurrency()},
                        {"seed", o.seed},
                        {"opencv", have_opencv},
                        {"nlm", {{"h_factor", o.nlm_h_factor}, {"template_window", 7}, {"search_window", 21}}},
                        {"datasets", jsets},
                        {"one_core", one_core}};
  if (o.json) {
    std::cout << result.dump(2) << "\n";
    return 0;
  }
  std::printf("restore bench: prior %s (K = %d), threads %d\n", prior_path.c_str(), prior.size(),
              int(result["threads"].get<int>()));
  for (const auto& d : jsets) {
    for (const auto& [name, f] : d["over_all_sigmas"].items())
      std::printf("%-6s all sigmas: %-14s speed-up vs exact %7.2fx (CPU %7.2fx)  mean PSNR %+6.3f dB\n",
                  d["name"].get<std::string>().c_str(), name.c_str(), f["speedup_vs_exact"].get<double>(),
                  f["cpu_speedup_vs_exact"].get<double>(), f["psnr_minus_exact_db"].get<double>());
    for (const auto& s : d["per_sigma"]) {
      std::printf("%-6s sigma %5.1f  noisy %6.2f dB\n", d["name"].get<std::string>().c_str(), s["sigma"].get<double>(),
                  s["psnr_noisy"].get<double>());
      for (const auto& [name, f] : s["methods"].items()) {
        if (f.is_null()) {
          std::printf("    %-14s unavailable\n", name.c_str());
          continue;
        }
        std::printf("    %-14s PSNR %6.2f dB  SSIM %.4f  %8.3f s/image (CPU %8.3f s)", name.c_str(),
                    f["psnr"].get<double>(), f["ssim"].get<double>(), f["seconds"].get<double>(),
                    f["cpu_seconds"].get<double>());
        if (s["ratios"].contains(name))
          std::printf("  speed-up vs exact %7.2fx  PSNR %+6.2f dB", s["ratios"][name]["speedup_vs_exact"].get<double>(),
                      s["ratios"][name]["psnr_minus_exact_db"].get<double>());
        std::printf("\n");
      }
    }
  }
  if (!one_core.is_null())
    for (const auto& [name, f] : one_core["methods"].items())
      std::printf("one core %lldx%lld sigma 25: %-14s %8.3f s  PSNR %6.2f dB\n",
                  static_cast<long long>(one_core["width"].get<int>()),
                  static_cast<long long>(one_core["height"].get<int>()), name.c_str(), f["seconds"].get<double>(),
                  f["psnr"].get<double>());
  return 0;
}

}  // namespace mrf3d::bench

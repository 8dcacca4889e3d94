#pragma once
// The restoration benchmark: EPLL denoising with every named method (restore/epll_methods.h; "exact" = brute-force
// dominant Gaussian) and OpenCV's cv::fastNlMeansDenoising as the familiar peer, in one process, on the same noisy
// images with the same prior: Set12 and a subset of BSD68 at σ = 15, 25, 50; plus the time of one 512×512 grey image
// on one core (tbb::global_control with 1 thread; OpenCV also set to 1 thread).
//
// Inputs: $MRF3D_DATA/images/set12 (12 images: 7 of 256², 5 of 512²) and $MRF3D_DATA/images/bsd68 (68 of 481×321);
// the BSD68 subset is its first `bsd68_images` files in name order (test001.png …). Noise: N(0, σ²) per pixel from
// derive_rng(seed, image·|σ| + σ index), not clamped or quantised for EPLL (the EPLL papers' protocol); OpenCV takes
// 8-bit input only, so it gets round(clamp(noisy)) of the same noisy image. PSNR is of the result clamped to [0, 1].
// fastNlMeansDenoising: templateWindowSize 7 and searchWindowSize 21 (OpenCV's documented recommendations); OpenCV
// documents no h(σ) rule, only that a larger h removes more noise and more detail, so h = σ (on the 0–255 scale):
// OpenCV weighs a candidate by exp(−d²/h²) with d² the mean squared patch difference, which is ≈ 2σ² between two
// noisy copies of one patch, so h = σ gives such matches weight e⁻² (`nlm_h_factor` scales it).
//
// `filters` (--filters): instead, the building blocks on one thread, CPU ms per call after a warm-up: GuidedFilter on
// 512×512 (r = 2, 4, 6, 8; guide statistics reused and one-shot), filter_cost_volume with 200 labels on 128×128
// (r = 2, 4), fft_deconvolve_step on 512×512 with Levin kernel 1 (circular and padded). No prior needed.

#include <cstdint>
#include <string>
#include <vector>

namespace mrf3d::bench {

struct RestoreBenchOptions {
  std::string prior;                          // GMM prior (.gmm); empty = the MRF3D_PRIOR environment variable
  std::string data;                           // shared data root; empty = $MRF3D_DATA or ../shared/data of the source
  std::vector<double> sigmas{15, 25, 50};     // noise levels, 0–255 scale
  std::vector<std::string> methods{"exact"};  // EPLL methods (restore/epll_methods.h)
  int set12_images = 12;                      // first N Set12 images
  int bsd68_images = 8;                       // first N BSD68 images (the documented subset)
  int crop = 0;                               // centre-crop every image to at most crop² (0 = whole images)
  int one_core_size = 512;    // side of the one-core timing image (centre crop of Set12 08.png); 0 = skip
  double nlm_h_factor = 1.0;  // fastNlMeansDenoising h = factor · σ
  int threads = 0;            // worker threads (TBB and OpenCV); 0 = all cores
  std::uint64_t seed = 0;     // noise seed
  bool json = false;          // print one JSON object instead of a table
  bool filters = false;  // instead: one-core CPU timings of the guided filter, Potts cost-volume filter, FFT x-step
};

// Runs the benchmark and prints its figures to stdout. Returns the process exit code.
// JSON: {"datasets":[{"name","images":[...],"per_sigma":[{"sigma","psnr_noisy","methods":{name:{"psnr","ssim",
// "seconds" (wall, per image),"cpu_seconds" (process CPU, all threads)}},"ratios":{name:{"speedup_vs_exact",
// "cpu_speedup_vs_exact","psnr_minus_exact_db"}}}]}],"one_core":{...},...}; OpenCV
// fields are null without it.
int run_restore_bench(const RestoreBenchOptions& options);

}  // namespace mrf3d::bench

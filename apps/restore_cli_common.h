#pragma once
// Helpers of the restoration subcommands (denoise, deblur, eval restore): 8-bit images as per-channel grey planes in
// [0, 1], and quality figures over channels.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "mrf3d/geometry/image.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/epll_methods.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/grey_image.h"
#include "mrf3d/restore/image_metrics.h"
#include "mrf3d/util/error.h"

namespace mrf3d::cli {

// The indexed methods' search options (--index-radius, --index-epsilon, --index-leaf-classes,
// --index-tile-labels), bound to `search`; shared by denoise, deblur and eval restore.
inline void add_index_search_options(CLI::App& sub, EpllIndexSearch& search) {
  sub.add_option("--index-radius", search.radius, "Indexed: guided-filter radius on the patch grid")
      ->check(CLI::Range(0, 64));
  sub.add_option("--index-epsilon", search.epsilon, "Indexed: guided-filter epsilon")->check(CLI::PositiveNumber);
  sub.add_option("--index-leaf-classes", search.leaf_classes, "Indexed: classes of each leaf in the cost volume")
      ->check(CLI::Range(1, 10000));
  sub.add_option("--index-tile-labels", search.tile_labels,
                 "Indexed: labels filtered per tile, the most frequent (0 = all)")
      ->check(CLI::NonNegativeNumber);
}

// indexed-shortlist's candidate sources besides the index (--full-scan-iterations, --previous-radius), bound to
// the two values; their defaults (the denoising configuration) are the caller's.
inline void add_shortlist_source_options(CLI::App& sub, int& full_scan_iterations, int& previous_radius) {
  sub.add_option("--full-scan-iterations", full_scan_iterations,
                 "indexed-shortlist, denoising: the first N iterations score every component instead of the index's "
                 "candidates (default " +
                     std::to_string(kDefaultEpllDenoiseFullScanIterations) + ")")
      ->check(CLI::Range(0, 1000));
  sub.add_option("--previous-radius", previous_radius,
                 "indexed-shortlist, denoising: also offer the components the previous iteration chose within R "
                 "grid patches (-1 = off; default " +
                     std::to_string(kDefaultEpllDenoisePreviousRadius) + ")")
      ->check(CLI::Range(-1, 64));
}

// True when every pixel has R = G = B (a grey image stored as colour), or the image has one channel.
inline bool is_grey_image(const ColorImage& im) {
  if (im.channels() == 1) return true;
  for (std::size_t i = 0; i + 2 < im.size(); i += 3)
    if (im.data()[i] != im.data()[i + 1] || im.data()[i] != im.data()[i + 2]) return false;
  return true;
}

// One grey plane for a grey image, else one per channel (R, G, B), each in [0, 1].
inline std::vector<Eigen::MatrixXf> image_planes(const ColorImage& im) {
  std::vector<Eigen::MatrixXf> planes;
  const int channels = is_grey_image(im) ? 1 : im.channels();
  for (int c = 0; c < channels; ++c) planes.push_back(to_grey_image(im, c));
  return planes;
}

// The planes quantised to 8 bits as an RGB image (one plane: R = G = B).
inline ColorImage planes_to_image(const std::vector<Eigen::MatrixXf>& planes) {
  const int h = static_cast<int>(planes.front().rows()), w = static_cast<int>(planes.front().cols());
  ColorImage out(w, h, 3);
  for (int c = 0; c < 3; ++c) {
    const ColorImage q = from_grey_image(planes[planes.size() == 1 ? 0 : c], 1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) out.at(x, y, c) = q.at(x, y);
  }
  return out;
}

// Reads the image to restore. Throws mrf3d::InputError naming `path` if it is empty or smaller than one patch of
// `prior`.
inline ColorImage read_restore_input(const std::string& path, const GaussianMixture& prior) {
  const ColorImage image = read_color_image(path);
  const int p = static_cast<int>(std::lround(std::sqrt(double(prior.dim()))));
  if (image.empty()) throw InputError(path, "", "image is empty");
  if (image.width() < p || image.height() < p)
    throw InputError(path, "",
                     "image " + std::to_string(image.width()) + "x" + std::to_string(image.height()) +
                         " is smaller than the prior's " + std::to_string(p) + "x" + std::to_string(p) + " patch");
  return image;
}

// Adds one channel's stage times to a running total.
inline void add_stage_times(EpllDiagnostics& total, const EpllDiagnostics& d) {
  total.z_step_seconds += d.z_step_seconds;
  total.selection_seconds += d.selection_seconds;
  total.x_step_seconds += d.x_step_seconds;
  total.precompute_seconds += d.precompute_seconds;
}

// PSNR (peak 1) over all planes together: one MSE.
inline double planes_psnr(const std::vector<Eigen::MatrixXf>& a, const std::vector<Eigen::MatrixXf>& b) {
  double mse = 0;
  for (std::size_t c = 0; c < a.size(); ++c) mse += (a[c] - b[c]).cast<double>().squaredNorm() / double(a[c].size());
  mse /= double(a.size());
  return mse > 0 ? 10 * std::log10(1 / mse) : std::numeric_limits<double>::infinity();
}

// Mean SSIM over planes (planes at least 11×11).
inline double planes_ssim(const std::vector<Eigen::MatrixXf>& a, const std::vector<Eigen::MatrixXf>& b) {
  double s = 0;
  for (std::size_t c = 0; c < a.size(); ++c) s += compute_ssim(a[c], b[c]);
  return s / double(a.size());
}

// --patch-stride value: "S" (both axes) or "SYxSX" (rows, columns: "1x2" = every row of origins, every second
// column), each in 1..64. Throws InputError naming the option otherwise.
inline void parse_patch_stride(const std::string& text, int& stride_y, int& stride_x) {
  const auto number = [&](const std::string& t) {
    int v = 0;
    std::size_t used = 0;
    try {
      v = std::stoi(t, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (t.empty() || used != t.size() || v < 1 || v > 64)
      throw InputError("--patch-stride", text, "expected S or SYxSX with strides in 1..64");
    return v;
  };
  const std::size_t x = text.find('x');
  stride_y = number(x == std::string::npos ? text : text.substr(0, x));
  stride_x = x == std::string::npos ? stride_y : number(text.substr(x + 1));
}

}  // namespace mrf3d::cli

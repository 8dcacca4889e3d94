#include "mrf3d/sensor/kinect_noise_model.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

double kinect_axial_sigma(double z, double theta) {
  if (!(z > 0) || !std::isfinite(z))
    throw InputError("kinect_axial_sigma", "", "depth must be positive and finite, got " + std::to_string(z));
  constexpr double kHalfPi = std::numbers::pi / 2;
  const double t = std::clamp(theta, 0.0, kHalfPi - 1e-3);
  const double g = kHalfPi - t;
  return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4) + 0.0001 / std::sqrt(z) * t * t / (g * g);
}

namespace {

void require_option(bool ok, const std::string& problem) {
  if (!ok) throw InputError("kinect noise options", "", problem);
}

void check_inputs(const DepthRender& render, const PinholeCameraIntrinsic& in, const KinectNoiseOptions& o) {
  const int w = in.width(), h = in.height();
  if (render.depth.width() != w || render.depth.height() != h || render.depth.channels() != 1)
    throw InputError("render", "depth",
                     "image is " + std::to_string(render.depth.width()) + "x" + std::to_string(render.depth.height()) +
                         "x" + std::to_string(render.depth.channels()) + ", intrinsic expects " + std::to_string(w) +
                         "x" + std::to_string(h) + "x1");
  if (render.normals.width() != w || render.normals.height() != h || render.normals.channels() != 3)
    throw InputError("render", "normals",
                     "image is " + std::to_string(render.normals.width()) + "x" +
                         std::to_string(render.normals.height()) + "x" + std::to_string(render.normals.channels()) +
                         ", expected " + std::to_string(w) + "x" + std::to_string(h) + "x3");
  require_option(o.min_depth >= 0 && o.max_depth > o.min_depth && std::isfinite(o.max_depth),
                 "working range must satisfy 0 <= min_depth < max_depth < inf");
  require_option(o.max_incidence_deg > 0 && o.max_incidence_deg <= 90, "max_incidence_deg must be in (0, 90]");
  require_option(o.lateral_sigma_px >= 0 && o.lateral_sigma_px <= 10, "lateral_sigma_px must be in [0, 10]");
  require_option(o.baseline_m > 0 && std::isfinite(o.baseline_m), "baseline_m must be positive");
  require_option(o.disparity_focal_px > 0 && std::isfinite(o.disparity_focal_px),
                 "disparity_focal_px must be positive");
  require_option(o.subpixel >= 1 && std::isfinite(o.subpixel), "subpixel must be >= 1");
  require_option(o.random_dropout >= 0 && o.random_dropout <= 1, "random_dropout must be in [0, 1]");
  require_option(o.edge_jump_relative > 0 && std::isfinite(o.edge_jump_relative),
                 "edge_jump_relative must be positive");
}

// 1 where pixel (x, y) and one of its 4-neighbours straddle a depth discontinuity.
bool is_discontinuity(const DepthImage& d, int x, int y, float jump) {
  const float z = d.at(x, y);
  auto differs = [&](int xn, int yn) {
    const float zn = d.at(xn, yn);
    if ((z > 0) != (zn > 0)) return true;
    return z > 0 && std::abs(z - zn) > jump * std::min(z, zn);
  };
  return (x > 0 && differs(x - 1, y)) || (x + 1 < d.width() && differs(x + 1, y)) || (y > 0 && differs(x, y - 1)) ||
         (y + 1 < d.height() && differs(x, y + 1));
}

// Pixels within `radius` (Chebyshev) of a discontinuity: separable dilation of the discontinuity mask.
std::vector<std::uint8_t> edge_band(const DepthImage& d, float jump, int radius) {
  const int w = d.width(), h = d.height();
  std::vector<std::uint8_t> edge(static_cast<std::size_t>(w) * h), tmp(edge.size()), band(edge.size());
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y)
      for (int x = 0; x < w; ++x) edge[static_cast<std::size_t>(y) * w + x] = is_discontinuity(d, x, y, jump);
    for (int y = r.begin(); y != r.end(); ++y) {
      const std::uint8_t* e = &edge[static_cast<std::size_t>(y) * w];
      std::uint8_t* t = &tmp[static_cast<std::size_t>(y) * w];
      for (int x = 0; x < w; ++x) {
        std::uint8_t v = 0;
        for (int k = std::max(0, x - radius); k <= std::min(w - 1, x + radius) && !v; ++k) v = e[k];
        t[x] = v;
      }
    }
  });
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y)
      for (int x = 0; x < w; ++x) {
        std::uint8_t v = 0;
        for (int k = std::max(0, y - radius); k <= std::min(h - 1, y + radius) && !v; ++k)
          v = tmp[static_cast<std::size_t>(k) * w + x];
        band[static_cast<std::size_t>(y) * w + x] = v;
      }
  });
  return band;
}

// IR shadow along each row: the projector at +b along x sees the point of column u, depth z at projector column
// u − fx·b/z; scanning right to left, a point whose projector column exceeds the smallest one seen so far is hidden
// from the projector by a nearer surface to its right.
std::vector<std::uint8_t> ir_shadow_mask(const DepthImage& d, double fx_b) {
  const int w = d.width(), h = d.height();
  std::vector<std::uint8_t> shadow(static_cast<std::size_t>(w) * h, 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y) {
      const float* z = d.row(y);
      std::uint8_t* s = &shadow[static_cast<std::size_t>(y) * w];
      double min_up = std::numeric_limits<double>::infinity();
      for (int x = w - 1; x >= 0; --x) {
        if (!(z[x] > 0)) continue;
        const double up = x - fx_b / z[x];
        if (up > min_up + 1e-6)
          s[x] = 1;
        else
          min_up = up;
      }
    }
  });
  return shadow;
}

}  // namespace

DepthImage apply_kinect_noise(const DepthRender& render, const PinholeCameraIntrinsic& intrinsic,
                              const KinectNoiseOptions& o, Rng& rng) {
  check_inputs(render, intrinsic, o);
  const int w = intrinsic.width(), h = intrinsic.height();
  const std::uint64_t seed = rng();
  const DepthImage& depth = render.depth;
  const float* normals = render.normals.data();

  const bool lateral = o.lateral && o.lateral_sigma_px > 0;
  const int radius = std::max(1, static_cast<int>(std::ceil(2 * o.lateral_sigma_px)));
  const std::vector<std::uint8_t> band =
      lateral ? edge_band(depth, static_cast<float>(o.edge_jump_relative), radius) : std::vector<std::uint8_t>();
  const bool shadow_on = o.dropout && o.ir_shadow;
  const std::vector<std::uint8_t> shadow =
      shadow_on ? ir_shadow_mask(depth, intrinsic.fx() * o.baseline_m) : std::vector<std::uint8_t>();

  const double fx = intrinsic.fx(), fy = intrinsic.fy(), cx = intrinsic.cx(), cy = intrinsic.cy();
  const double disparity_scale = o.disparity_focal_px * o.baseline_m * o.subpixel;  // z · (disparity steps)
  const double cos_max = std::cos(o.max_incidence_deg * std::numbers::pi / 180.0);

  DepthImage out(w, h, 1, 0.0f);
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y) {
      Rng row_rng = derive_rng(seed, static_cast<std::uint64_t>(y));
      std::normal_distribution<double> gauss(0.0, 1.0);
      std::uniform_real_distribution<double> uniform(0.0, 1.0);
      float* dst = out.row(y);
      for (int x = 0; x < w; ++x) {
        // 1. lateral: re-sample from a displaced neighbour near depth edges.
        int sx = x, sy = y;
        if (lateral && band[static_cast<std::size_t>(y) * w + x]) {
          const double dx = std::round(gauss(row_rng) * o.lateral_sigma_px);
          const double dy = std::round(gauss(row_rng) * o.lateral_sigma_px);
          sx = std::clamp(x + static_cast<int>(dx), 0, w - 1);
          sy = std::clamp(y + static_cast<int>(dy), 0, h - 1);
        }
        const std::size_t s = static_cast<std::size_t>(sy) * w + sx;
        double z = depth.data()[s];
        if (!(z > 0)) continue;
        // Incidence angle at the source sample: between its camera ray and its (camera-facing) normal.
        const double rx = (sx - cx) / fx, ry = (sy - cy) / fy;
        const double ray_len = std::sqrt(rx * rx + ry * ry + 1.0);
        const float* n = normals + 3 * s;
        const double cos_theta = std::clamp(-(n[0] * rx + n[1] * ry + n[2]) / ray_len, 0.0, 1.0);
        // 2. axial noise.
        if (o.axial) z += gauss(row_rng) * kinect_axial_sigma(z, std::acos(cos_theta));
        // 3. disparity quantisation: z = disparity_scale / k, k integer.
        if (o.quantize) {
          if (!(z > 0)) continue;
          const double k = std::round(disparity_scale / z);
          if (k < 1) continue;
          z = disparity_scale / k;
        }
        // 4. dropout.
        if (o.dropout) {
          const double p = std::min(1.0, o.random_dropout / std::max(cos_theta * cos_theta, 1e-12));
          const bool random_drop = uniform(row_rng) < p;
          if (z < o.min_depth || z > o.max_depth || cos_theta < cos_max || random_drop || (shadow_on && shadow[s]))
            continue;
        }
        if (!(z > 0)) continue;
        dst[x] = static_cast<float>(z);
      }
    }
  });
  return out;
}

}  // namespace mrf3d

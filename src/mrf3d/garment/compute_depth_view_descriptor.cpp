#include "mrf3d/garment/compute_depth_view_descriptor.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

int depth_view_descriptor_size(const DepthViewDescriptorOptions& o) {
  auto require = [](bool ok, const char* field, const std::string& problem) {
    if (!ok) throw InputError("depth view descriptor", field, problem);
  };
  require(o.grid >= 2 && o.grid <= 1024, "grid", "must be in [2, 1024], got " + std::to_string(o.grid));
  require(o.supersamples >= 1 && o.supersamples <= 16, "supersamples", "must be in [1, 16]");
  require(std::isfinite(o.background) && o.background > 0, "background", "must be positive and finite");
  require(std::isfinite(o.size_weight) && o.size_weight >= 0, "size_weight", "must be non-negative and finite");
  return o.grid * o.grid + 2;
}

bool compute_depth_view_descriptor(const DepthImage& depth, const PinholeCameraIntrinsic& k, const CameraBox& box,
                                   const DepthViewDescriptorOptions& o, std::span<float> out) {
  const int dim = depth_view_descriptor_size(o);
  if (static_cast<int>(out.size()) != dim)
    throw Error("depth view descriptor: output has " + std::to_string(out.size()) + " values, needs " +
                std::to_string(dim));
  if (depth.width() != k.width() || depth.height() != k.height() || depth.channels() != 1)
    throw Error("depth view descriptor: the depth image (" + std::to_string(depth.width()) + "×" +
                std::to_string(depth.height()) + ") does not match the camera (" + std::to_string(k.width()) + "×" +
                std::to_string(k.height()) + ")");
  const int w = depth.width(), h = depth.height();
  const float fx = static_cast<float>(k.fx()), fy = static_cast<float>(k.fy());
  const float cx = static_cast<float>(k.cx()), cy = static_cast<float>(k.cy());

  // Segmentation: a garment mask (the depth where inside the box, 0 elsewhere), its bounding box, its depths.
  std::vector<float> mask(static_cast<std::size_t>(w) * h, 0.f);
  std::vector<float> zs;
  int u0 = w, u1 = -1, v0 = h, v1 = -1;
  for (int v = 0; v < h; ++v) {
    const float* row = depth.row(v);
    const float yr = (static_cast<float>(v) - cy) / fy;
    for (int u = 0; u < w; ++u) {
      const float z = row[u];
      if (!(z > 0) || !std::isfinite(z) || z < box.min.z() || z > box.max.z()) continue;
      const float x = (static_cast<float>(u) - cx) / fx * z, y = yr * z;
      if (x < box.min.x() || x > box.max.x() || y < box.min.y() || y > box.max.y()) continue;
      mask[static_cast<std::size_t>(v) * w + u] = z;
      zs.push_back(z);
      u0 = std::min(u0, u);
      u1 = std::max(u1, u);
      v0 = std::min(v0, v);
      v1 = std::max(v1, v);
    }
  }
  const int g = o.grid;
  if (static_cast<int>(zs.size()) < std::max(1, o.min_pixels)) {
    std::fill(out.begin(), out.begin() + g * g, o.background);
    out[static_cast<std::size_t>(g * g)] = out[static_cast<std::size_t>(g * g + 1)] = 0.f;
    return false;
  }
  const auto mid = zs.begin() + static_cast<std::ptrdiff_t>(zs.size() / 2);
  std::nth_element(zs.begin(), mid, zs.end());
  const float z_med = *mid;

  // The square window (pixel units) centred on the bounding box.
  const float bw = static_cast<float>(u1 - u0 + 1), bh = static_cast<float>(v1 - v0 + 1);
  const float side = std::max(bw, bh);
  const float left = 0.5f * static_cast<float>(u0 + u1 + 1) - 0.5f * side;
  const float top = 0.5f * static_cast<float>(v0 + v1 + 1) - 0.5f * side;
  const float side_m = side * z_med / (0.5f * (fx + fy));
  const float inv_side_m = 1.f / side_m, bg = o.background;
  const int s = o.supersamples;
  const float step = side / static_cast<float>(g * s);
  const float inv_samples = 1.f / static_cast<float>(s * s);
  for (int j = 0; j < g; ++j)
    for (int i = 0; i < g; ++i) {
      float sum = 0;
      for (int b = 0; b < s; ++b) {
        const int v = static_cast<int>(std::floor(top + (static_cast<float>(j * s + b) + 0.5f) * step));
        for (int a = 0; a < s; ++a) {
          const int u = static_cast<int>(std::floor(left + (static_cast<float>(i * s + a) + 0.5f) * step));
          float value = bg;
          if (u >= 0 && u < w && v >= 0 && v < h) {
            const float z = mask[static_cast<std::size_t>(v) * w + u];
            if (z > 0) value = std::clamp((z - z_med) * inv_side_m, -bg, bg);
          }
          sum += value;
        }
      }
      out[static_cast<std::size_t>(j * g + i)] = sum * inv_samples;
    }
  out[static_cast<std::size_t>(g * g)] = o.size_weight * bw * z_med / fx;
  out[static_cast<std::size_t>(g * g + 1)] = o.size_weight * bh * z_med / fy;
  return true;
}

}  // namespace mrf3d

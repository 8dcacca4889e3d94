#include "mrf3d/sensor/depth_to_points.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

void check_inputs(const char* fn, const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                  const CameraBox* box) {
  if (depth.channels() > 1)
    throw Error(std::string(fn) + ": depth image has " + std::to_string(depth.channels()) + " channels, expected 1");
  if (depth.width() != intrinsic.width() || depth.height() != intrinsic.height())
    throw Error(std::string(fn) + ": depth image is " + std::to_string(depth.width()) + "x" +
                std::to_string(depth.height()) + " but the camera intrinsics are " + std::to_string(intrinsic.width()) +
                "x" + std::to_string(intrinsic.height()));
  if (box) {
    if (!box->min.allFinite() || !box->max.allFinite()) throw Error(std::string(fn) + ": box corner is not finite");
    for (int a = 0; a < 3; ++a)
      if (box->min[a] > box->max[a])
        throw Error(std::string(fn) + ": box min " + std::to_string(box->min[a]) + " > max " +
                    std::to_string(box->max[a]) + " on axis " + "xyz"[a]);
  }
}

// Precomputed (u − cx)/fx and (v − cy)/fy per column and row.
struct Rays {
  std::vector<float> x, y;  // per column, per row
  explicit Rays(const PinholeCameraIntrinsic& k) : x(k.width()), y(k.height()) {
    for (int u = 0; u < k.width(); ++u) x[u] = static_cast<float>((u - k.cx()) / k.fx());
    for (int v = 0; v < k.height(); ++v) y[v] = static_cast<float>((v - k.cy()) / k.fy());
  }
};

inline bool valid(float z) { return std::isfinite(z) && z > 0; }

inline bool inside(const Eigen::Vector3f& p, const CameraBox& b) {
  return (p.array() >= b.min.array()).all() && (p.array() <= b.max.array()).all();
}

}  // namespace

Points3f depth_to_points(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                         const Eigen::Matrix4d& camera_to_world, const std::optional<CameraBox>& box, int stride) {
  check_inputs("depth_to_points", depth, intrinsic, box ? &*box : nullptr);
  if (stride < 1) throw Error("depth_to_points: stride " + std::to_string(stride) + " is less than 1");
  if (!camera_to_world.allFinite()) throw Error("depth_to_points: camera_to_world is not finite");
  if (depth.empty()) return Points3f(0, 3);
  const Rays rays(intrinsic);
  const Eigen::Matrix3f rot = camera_to_world.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f trans = camera_to_world.topRightCorner<3, 1>().cast<float>();

  const int cols = (depth.width() + stride - 1) / stride;
  const int rows = (depth.height() + stride - 1) / stride;
  // Each output row of pixels writes into its own slot range, then the slots are compacted in order.
  Points3f out(static_cast<Eigen::Index>(cols) * rows, 3);
  std::vector<Eigen::Index> kept(rows);
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const tbb::blocked_range<int>& r) {
    for (int j = r.begin(); j != r.end(); ++j) {
      const int v = j * stride;
      const float* line = depth.row(v);
      Eigen::Index slot = static_cast<Eigen::Index>(j) * cols;
      const Eigen::Index first = slot;
      for (int u = 0; u < depth.width(); u += stride) {
        const float z = line[u];
        if (!valid(z)) continue;
        const Eigen::Vector3f p(rays.x[u] * z, rays.y[v] * z, z);
        if (box && !inside(p, *box)) continue;
        out.row(slot++) = (rot * p + trans).transpose();
      }
      kept[j] = slot - first;
    }
  });
  Eigen::Index n = 0;
  for (int j = 0; j < rows; ++j) {
    const Eigen::Index from = static_cast<Eigen::Index>(j) * cols;
    if (n != from && kept[j] > 0)
      std::memmove(out.data() + 3 * n, out.data() + 3 * from, sizeof(float) * 3 * static_cast<std::size_t>(kept[j]));
    n += kept[j];
  }
  out.conservativeResize(n, 3);
  return out;
}

DepthImage crop_depth_to_box(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic, const CameraBox& box) {
  check_inputs("crop_depth_to_box", depth, intrinsic, &box);
  DepthImage out = depth;
  if (depth.empty()) return out;
  const Rays rays(intrinsic);
  tbb::parallel_for(tbb::blocked_range<int>(0, depth.height(), 8), [&](const tbb::blocked_range<int>& r) {
    for (int v = r.begin(); v != r.end(); ++v) {
      float* line = out.row(v);
      for (int u = 0; u < depth.width(); ++u) {
        const float z = line[u];
        if (!valid(z) || !inside(Eigen::Vector3f(rays.x[u] * z, rays.y[v] * z, z), box)) line[u] = 0;
      }
    }
  });
  return out;
}

}  // namespace mrf3d

#include "mrf3d/sensor/fuse_frames.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

DepthImage prepared_depth(const DepthFrameSource& source, int i, const FuseOptions& options) {
  DepthImage depth = source.depth(i);
  if (depth.width() != source.intrinsic.width() || depth.height() != source.intrinsic.height())
    throw Error("frame " + std::to_string(i) + ": depth image is " + std::to_string(depth.width()) + "x" +
                std::to_string(depth.height()) + " but the intrinsics are for " +
                std::to_string(source.intrinsic.width()) + "x" + std::to_string(source.intrinsic.height()));
  if (options.box) depth = crop_depth_to_box(depth, source.intrinsic, *options.box);
  for (std::size_t p = 0; p < depth.size(); ++p)
    if (!(depth.data()[p] <= options.max_depth)) depth.data()[p] = 0;
  return depth;
}

// Bounds of the observed points (every 4th pixel), in the world frame.
Eigen::AlignedBox3f observed_bounds(const DepthImage& depth, const PinholeCameraIntrinsic& k,
                                    const Eigen::Matrix4d& pose) {
  Eigen::AlignedBox3f box;
  const Points3f p = depth_to_points(depth, k, pose, std::nullopt, 4);
  for (Eigen::Index r = 0; r < p.rows(); ++r) box.extend(p.row(r).transpose());
  return box;
}

TsdfVolumeOptions volume_for(const Eigen::AlignedBox3f& bounds, const FuseOptions& options) {
  TsdfVolumeOptions v;
  const Eigen::Vector3f size = bounds.sizes();
  v.voxel_size = options.voxel_size > 0 ? options.voxel_size : size.maxCoeff() / 256.0f;
  if (!(v.voxel_size > 0)) throw Error("fuse: the observed surface has zero extent");
  for (int a = 0; a < 3; ++a) {
    v.dims[a] = std::max(8, static_cast<int>(std::ceil(size[a] / v.voxel_size)) + 2);
    if (options.voxel_size <= 0) v.dims[a] = std::min(v.dims[a], options.max_dims);
  }
  v.origin = bounds.center() - 0.5f * v.voxel_size * v.dims.cast<float>();
  v.truncation = options.truncation_voxels * v.voxel_size;
  v.max_depth = options.max_depth;
  return v;
}

}  // namespace

FuseResult fuse_frames(const DepthFrameSource& source, const FuseOptions& options,
                       const std::function<void()>& progress) {
  if (source.count <= 0) throw Error("fuse: there is no frame to fuse");
  if (!options.track && (!source.poses || static_cast<int>(source.poses->size()) < source.count))
    throw Error("fuse: camera poses are missing or fewer than the frames; give a trajectory or use tracking");
  const Eigen::Matrix4d first_pose =
      source.poses && !source.poses->empty() ? source.poses->front() : Eigen::Matrix4d::Identity();

  // Volume bounds: given, or from the observed points (all frames with known poses; the first frame when tracking,
  // padded, since the rest of the object is not seen yet).
  Eigen::AlignedBox3f bounds;
  if (options.bounds) {
    bounds = *options.bounds;
  } else if (!options.track) {
    for (int i = 0; i < source.count; ++i)
      bounds.extend(observed_bounds(prepared_depth(source, i, options), source.intrinsic, (*source.poses)[i]));
    if (bounds.isEmpty()) throw Error("fuse: no frame has a valid depth pixel");
    const Eigen::Vector3f pad = Eigen::Vector3f::Constant(0.02f * bounds.sizes().maxCoeff());
    bounds = Eigen::AlignedBox3f(bounds.min() - pad, bounds.max() + pad);
  } else {
    const Eigen::AlignedBox3f first = observed_bounds(prepared_depth(source, 0, options), source.intrinsic, first_pose);
    if (first.isEmpty()) throw Error("fuse: the first frame has no valid depth pixel");
    const float extent = first.sizes().norm() * 0.8f;
    const Eigen::Vector3f view = first_pose.block<3, 1>(0, 2).cast<float>();
    const Eigen::Vector3f centre = first.center() + view * (0.3f * extent);
    bounds =
        Eigen::AlignedBox3f(centre - Eigen::Vector3f::Constant(extent), centre + Eigen::Vector3f::Constant(extent));
  }

  FuseResult result;
  result.volume = std::make_unique<TsdfVolume>(volume_for(bounds, options));
  spdlog::debug("fuse: volume {}x{}x{}, voxel {:.4f} m", result.volume->options().dims.x(),
                result.volume->options().dims.y(), result.volume->options().dims.z(),
                result.volume->options().voxel_size);

  Eigen::Matrix4d pose = first_pose, previous = first_pose;
  bool any_valid = false;
  for (int i = 0; i < source.count; ++i) {
    const DepthImage depth = prepared_depth(source, i, options);
    if (!options.track) {
      pose = (*source.poses)[i];
    } else if (i > 0) {
      // Frame-to-model: register the frame to the surface ray cast from the last pose; predict by constant velocity.
      const VertexNormalMap model = result.volume->raycast(source.intrinsic, pose);
      Points3f target(model.vertices.width() * model.vertices.height(), 3), normals(target.rows(), 3);
      Eigen::Index n = 0;
      const Eigen::Vector3f eye = pose.topRightCorner<3, 1>().cast<float>();
      const int w = model.vertices.width(), h = model.vertices.height();
      auto vertex = [&](int x, int y) { return Eigen::Map<const Eigen::Vector3f>(&model.vertices.at(x, y, 0)); };
      const float max_gap = 4 * result.volume->options().voxel_size;
      for (int y = 1; y + 1 < h; ++y)
        for (int x = 1; x + 1 < w; ++x) {
          // Normals from the vertex map's neighbours (KinectFusion): the TSDF gradient is unreliable at the edges
          // of the observed band, and a bad normal drags point-to-plane ICP.
          const auto c = vertex(x, y), l = vertex(x - 1, y), r = vertex(x + 1, y), u = vertex(x, y - 1),
                     d = vertex(x, y + 1);
          if (!c.allFinite() || !l.allFinite() || !r.allFinite() || !u.allFinite() || !d.allFinite()) continue;
          const Eigen::Vector3f dx = r - l, dy = d - u;
          if (dx.norm() > max_gap || dy.norm() > max_gap) continue;  // a depth discontinuity
          Eigen::Vector3f nn = dx.cross(dy);
          if (!(nn.norm() > 0)) continue;
          nn.normalize();
          const Eigen::Vector3f ray = (c - eye).normalized();
          if (nn.dot(ray) > 0) nn = -nn;
          // Skip model points seen edge-on: at silhouettes the TSDF holds "skirts" along the viewing rays.
          if (-nn.dot(ray) < options.min_model_cos) continue;
          target.row(n) = c.transpose();
          normals.row(n) = nn.transpose();
          ++n;
        }
      target.conservativeResize(n, 3);
      normals.conservativeResize(n, 3);
      const Points3f frame =
          depth_to_points(depth, source.intrinsic, Eigen::Matrix4d::Identity(), std::nullopt, options.icp_stride);
      const Eigen::Matrix4d predicted = pose * (previous.inverse() * pose);
      previous = pose;
      if (n >= 6 && frame.rows() >= 6) {
        IcpResult r = icp_point_to_plane(frame, target, normals, predicted, options.icp);
        pose = r.transform;
        result.tracking.push_back(r);
      } else {
        spdlog::warn("fuse: frame {}: too little surface to track; keeping the predicted pose", i);
        pose = predicted;
        result.tracking.push_back(IcpResult{predicted});
      }
    }
    for (std::size_t p = 0; p < depth.size() && !any_valid; ++p) any_valid = depth.data()[p] > 0;
    if (source.color) {
      const ColorImage color = source.color(i);
      result.volume->integrate(depth, source.intrinsic, pose, &color);
    } else {
      result.volume->integrate(depth, source.intrinsic, pose);
    }
    result.poses.push_back(pose);
    if (progress) progress();
  }
  if (!any_valid)
    throw Error("fuse: no frame has a valid depth pixel" + std::string(options.box ? " inside the box" : ""));
  return result;
}

}  // namespace mrf3d

#include "mrf3d/sensor/scan_mesh.h"

#include <Eigen/LU>
#include <algorithm>
#include <vector>

#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/sensor/fuse_frames.h"
#include "mrf3d/sensor/simulate_capture.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

ScanResult scan_mesh(const TriangleMesh& mesh, const ScanOptions& options, const std::function<void()>& progress) {
  CaptureOptions capture;
  capture.mode = CaptureMode::views;
  capture.frames = options.views;
  capture.object_size = options.object_size;
  capture.noise = options.noise;
  capture.noise_options = options.noise_options;
  capture.color = false;
  capture.seed = options.seed;
  const CaptureSetup setup = plan_capture(mesh, capture);

  std::vector<DepthImage> frames;
  frames.reserve(options.views);
  double valid = 0;
  simulate_capture(mesh, capture, setup, [&](const CapturedFrame& f) {
    frames.push_back(f.depth);
    valid += static_cast<double>(
                 std::count_if(f.depth.data(), f.depth.data() + f.depth.size(), [](float d) { return d > 0; })) /
             static_cast<double>(f.depth.size());
    if (progress) progress();
  });

  ScanResult result;
  result.valid_fraction = valid / options.views;
  FuseOptions fuse;
  result.voxel_size = options.voxel_size > 0 ? options.voxel_size : std::max(options.object_size / 160.0, 0.0015);
  fuse.voxel_size = static_cast<float>(result.voxel_size);
  fuse.track = options.track;
  fuse.max_depth = static_cast<float>(capture.noise_options.max_depth);
  DepthFrameSource source;
  source.count = options.views;
  source.intrinsic = capture.intrinsic;
  source.depth = [&](int i) { return frames[i]; };  // called more than once per frame
  source.poses = setup.camera_poses;
  const FuseResult fused = fuse_frames(source, fuse, progress);
  const TriangleMesh world = fused.volume->extract_triangle_mesh();
  if (world.empty()) throw Error("scan: the views saw no surface of the mesh");
  result.mesh = transform_mesh(world, setup.mesh_to_world.inverse());
  return result;
}

}  // namespace mrf3d

#include "mrf3d/sensor/simulate_capture.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/sensor/shade_color.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// Default camera distance: the object's longest side fills ~60 % of the narrower field of view, and no closer
// than the sensor's near range plus half the object.
double auto_distance(double size, const PinholeCameraIntrinsic& k, double min_depth) {
  const double half_fov_tan = std::min(k.width() / (2.0 * k.fx()), k.height() / (2.0 * k.fy()));
  return std::max(min_depth + 0.2 + size / 2, size / (1.2 * half_fov_tan) + size / 2);
}

}  // namespace

CaptureSetup plan_capture(const TriangleMesh& mesh, const CaptureOptions& options) {
  if (mesh.empty()) throw Error("capture: the mesh has no triangles");
  if (options.frames <= 0) throw Error("capture: the number of frames must be positive");
  if (options.object_size < 0 || !std::isfinite(options.object_size))
    throw Error("capture: object size must be positive (metres)");
  const Eigen::Vector3f lo = mesh.vertices().colwise().minCoeff(), hi = mesh.vertices().colwise().maxCoeff();
  const double longest = (hi - lo).maxCoeff();
  if (!(longest > 0)) throw Error("capture: the mesh is degenerate (zero extent)");

  CaptureSetup setup;
  setup.scale = options.object_size > 0 ? options.object_size / longest : 1.0;
  const Eigen::Vector3d centre = (0.5 * (lo + hi)).cast<double>();
  setup.mesh_to_world.setIdentity();
  setup.mesh_to_world.topLeftCorner<3, 3>() *= setup.scale;
  setup.mesh_to_world.topRightCorner<3, 1>() = -setup.scale * centre;
  const double size = longest * setup.scale;
  if (size < 0.01 || size > 10)
    throw Error("capture: the object would be " + std::to_string(size) +
                " m long; a depth sensor of this kind captures objects of 1 cm to 10 m (use --size)");

  const double distance =
      options.distance > 0 ? options.distance : auto_distance(size, options.intrinsic, options.noise_options.min_depth);
  Rng rng(options.seed);
  const Eigen::Vector3d up(0, 1, 0);
  switch (options.mode) {
    case CaptureMode::orbit:
      setup.camera_poses = orbit_trajectory(Eigen::Vector3d::Zero(), distance, options.elevation_deg, options.frames,
                                            options.jitter_m, rng);
      setup.object_poses.assign(options.frames, Eigen::Matrix4d::Identity());
      break;
    case CaptureMode::turntable: {
      const double el = options.elevation_deg * M_PI / 180.0;
      const Eigen::Vector3d eye(0, distance * std::sin(el), distance * std::cos(el));
      setup.camera_poses.assign(options.frames, look_at(eye, Eigen::Vector3d::Zero(), up));
      setup.object_poses = turntable_object_poses(options.pivot, up, options.frames);
      break;
    }
    case CaptureMode::views:
      setup.camera_poses = random_view_trajectory(Eigen::Vector3d::Zero(), distance, options.frames,
                                                  options.min_elevation_deg, options.max_elevation_deg, rng);
      setup.object_poses.assign(options.frames, Eigen::Matrix4d::Identity());
      break;
  }
  return setup;
}

void simulate_capture(const TriangleMesh& mesh, const CaptureOptions& options, const CaptureSetup& setup,
                      const std::function<void(const CapturedFrame&)>& sink) {
  const TriangleMesh world_mesh = transform_mesh(mesh, setup.mesh_to_world);
  const RaycastingScene scene(world_mesh);
  const int frames = static_cast<int>(setup.camera_poses.size());
  // Frames are rendered in parallel batches and delivered in order; each frame's noise has its own generator.
  const int batch = 8;
  std::vector<DepthImage> depth(batch);
  std::vector<std::optional<ColorImage>> color(batch);
  for (int start = 0; start < frames; start += batch) {
    const int n = std::min(batch, frames - start);
    tbb::parallel_for(0, n, [&](int b) {
      const int f = start + b;
      const DepthRender render = scene.render(options.intrinsic, setup.camera_poses[f], setup.object_poses[f]);
      if (options.noise) {
        Rng frame_rng = derive_rng(options.seed, static_cast<std::uint64_t>(f) + 1);
        depth[b] = apply_kinect_noise(render, options.intrinsic, options.noise_options, frame_rng);
      } else {
        depth[b] = render.depth;
      }
      if (options.color) color[b] = shade_color(render, world_mesh);
    });
    for (int b = 0; b < n; ++b) sink(CapturedFrame{start + b, depth[b], color[b] ? &*color[b] : nullptr});
  }
}

}  // namespace mrf3d

#include "mrf3d/garment/reconstruct_hanging_garment.h"

#include <chrono>
#include <cmath>
#include <optional>

#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/sensor/capture_folder.h"
#include "mrf3d/sensor/kinect_noise_model.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

HangingReconstruction reconstruct_hanging_capture(const DepthFrameSource& frames, const HangingCaptureOptions& options,
                                                  const std::function<void()>& progress) {
  const HangingCaptureSetup setup = plan_hanging_capture(options);
  if (frames.count <= 0) throw Error("hanging reconstruction: there is no frame");
  DepthFrameSource source = frames;
  FuseOptions fuse;
  fuse.voxel_size = setup.voxel_size;
  fuse.truncation_voxels = options.truncation_voxels;
  fuse.max_depth = static_cast<float>(options.noise_options.max_depth);
  // fuse_frames pads the bounds by two voxels; shrink them so that the volume has exactly the rig's dims.
  const Eigen::Vector3f shrink = Eigen::Vector3f::Constant(1.01f * setup.voxel_size);
  fuse.bounds = Eigen::AlignedBox3f(setup.volume_bounds.min() + shrink, setup.volume_bounds.max() - shrink);
  fuse.box = setup.segmentation_box;
  const Eigen::Matrix4d camera = setup.capture.camera_poses.front();
  if (options.known_rotation) {
    // The camera relative to the garment at frame 0: C_i' = O_i⁻¹ C (the turntable angle of frame i).
    CameraTrajectory poses;
    for (int i = 0; i < frames.count; ++i)
      poses.push_back(
          setup.capture.object_poses[static_cast<std::size_t>(i) % setup.capture.object_poses.size()].inverse() *
          camera);
    source.poses = poses;
    fuse.track = false;
  } else {
    source.poses = CameraTrajectory{camera};
    fuse.track = true;
  }
  const auto t0 = std::chrono::steady_clock::now();
  FuseResult fused = fuse_frames(source, fuse, progress);
  HangingReconstruction r;
  r.fuse_seconds = seconds_since(t0);
  r.volume = std::move(fused.volume);
  r.poses = std::move(fused.poses);
  r.world_to_garment = setup.garment_to_world.inverse();
  r.frames = frames.count;
  return r;
}

HangingReconstruction reconstruct_hanging_garment(const TriangleMesh& garment_mesh,
                                                  const HangingCaptureOptions& options,
                                                  const std::function<void()>& progress,
                                                  const HangingFrameObserver& observer) {
  if (garment_mesh.empty()) throw Error("hanging reconstruction: the garment mesh has no triangles");
  const HangingCaptureSetup setup = plan_hanging_capture(options);
  const RaycastingScene scene(transform_mesh(garment_mesh, setup.garment_to_world));
  double render_seconds = 0, observer_seconds = 0;
  DepthFrameSource source;
  source.count = options.frames;
  source.intrinsic = options.intrinsic;
  // Frames are rendered on demand, exactly as simulate_capture renders them (same per-frame noise streams).
  source.depth = [&](int f) {
    const auto t0 = std::chrono::steady_clock::now();
    const DepthRender render = scene.render(options.intrinsic, setup.capture.camera_poses[static_cast<std::size_t>(f)],
                                            setup.capture.object_poses[static_cast<std::size_t>(f)]);
    DepthImage depth;
    if (options.noise) {
      Rng frame_rng = derive_rng(options.seed, static_cast<std::uint64_t>(f) + 1);
      depth = apply_kinect_noise(render, options.intrinsic, options.noise_options, frame_rng);
    } else {
      depth = render.depth;
    }
    render_seconds += seconds_since(t0);
    if (observer) {
      const auto t1 = std::chrono::steady_clock::now();
      observer(f, depth);
      observer_seconds += seconds_since(t1);
    }
    return depth;
  };
  HangingReconstruction r = reconstruct_hanging_capture(source, options, progress);
  r.render_seconds = render_seconds;
  r.observer_seconds = observer_seconds;
  r.fuse_seconds -= render_seconds + observer_seconds;
  return r;
}

HangingReconstruction reconstruct_hanging_capture_folder(const std::filesystem::path& dir,
                                                         const HangingCaptureOptions& options, int max_frames,
                                                         const std::function<void()>& progress) {
  CaptureFolderOverrides overrides;
  overrides.max_frames = max_frames;
  const CaptureFolder folder = open_capture_folder(dir, overrides);
  const auto& a = folder.intrinsic;
  const auto& b = options.intrinsic;
  if (a.width() != b.width() || a.height() != b.height() || std::abs(a.fx() - b.fx()) > 1e-6 ||
      std::abs(a.fy() - b.fy()) > 1e-6)
    throw InputError(dir.string(), "intrinsics", "the capture's camera differs from the rig's");
  DepthFrameSource source;
  source.count = static_cast<int>(folder.depth_files.size());
  source.intrinsic = folder.intrinsic;
  source.depth = [&](int i) {
    return read_depth_image(folder.depth_files[static_cast<std::size_t>(i)], folder.depth_scale);
  };
  return reconstruct_hanging_capture(source, options, progress);
}

}  // namespace mrf3d

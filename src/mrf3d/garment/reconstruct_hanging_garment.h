#pragma once
// Online reconstruction of a hanging garment (seed §4.3.1): every frame of the fixed camera is segmented by the
// rig's camera-space box, the garment's rotation is compensated by frame-to-model ICP against the volume's ray-cast
// surface (or taken from the turntable when `known_rotation`), and the frames are averaged into a truncated SDF.
// The volume lies in the world frame of the first frame (the garment's pose at frame 0).
#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <memory>

#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/geometry/camera_trajectory.h"
#include "mrf3d/sensor/fuse_frames.h"
#include "mrf3d/sensor/tsdf_volume.h"

namespace mrf3d {

struct HangingReconstruction {
  std::unique_ptr<TsdfVolume> volume;  // the fused TSDF, world frame
  Eigen::Matrix4d world_to_garment;    // world → garment frame (z up, nominal held point at the origin)
  CameraTrajectory poses;              // camera-to-world pose used per frame (compensated rotation)
  double render_seconds = 0;           // simulated frames only: ray casting + noise
  double fuse_seconds = 0;             // segmentation, ICP and integration (the reconstruction proper)
  double observer_seconds = 0;         // time spent in the caller's per-frame observer (not in fuse_seconds)
  int frames = 0;                      // frames fused
};

// Inputs: `frames` — depth frames of the rig in `options` (their count may be below options.frames: every frame
// given is used, the turntable angles are those of options.frames); `options` the rig. `progress` after each frame.
// Output: the reconstruction. Throws mrf3d::Error if no frame has a pixel inside the segmentation box.
HangingReconstruction reconstruct_hanging_capture(const DepthFrameSource& frames, const HangingCaptureOptions& options,
                                                  const std::function<void()>& progress = {});

// Called with every frame of a simulated capture as it is rendered (frame index, the depth image the fusion
// gets), e.g. to run a per-frame method on exactly the frames of the reconstruction.
using HangingFrameObserver = std::function<void(int, const DepthImage&)>;

// Simulates the rig's capture of `garment_mesh` (garment frame, metres) frame by frame (ray casting + Kinect
// noise, the same frames write_hanging_capture stores) and reconstructs it, without touching the disk.
// `observer`, if set, sees every frame once (its time goes to observer_seconds, not fuse_seconds).
// Throws mrf3d::Error on an empty mesh.
HangingReconstruction reconstruct_hanging_garment(const TriangleMesh& garment_mesh,
                                                  const HangingCaptureOptions& options,
                                                  const std::function<void()>& progress = {},
                                                  const HangingFrameObserver& observer = {});

// Reconstructs a capture folder (sensor/capture_folder.h layout) taken with the rig `options`; `max_frames` > 0
// keeps only the first frames. Throws mrf3d::InputError naming the folder when it holds no frame or its
// intrinsics differ from the rig's, and what the other overloads throw.
HangingReconstruction reconstruct_hanging_capture_folder(const std::filesystem::path& dir,
                                                         const HangingCaptureOptions& options, int max_frames = 0,
                                                         const std::function<void()>& progress = {});

}  // namespace mrf3d

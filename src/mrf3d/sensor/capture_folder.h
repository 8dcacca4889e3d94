#pragma once
// A capture folder, the layout `mrf3d capture` writes and `mrf3d fuse` reads (Open3D / Redwood RGB-D sequences use
// the same one):
//   depth/NNNNNN.png   16-bit depth, `depth_scale` units per metre (default 1000)
//   color/NNNNNN.png   colour frames (also accepted on reading: image/, rgb/ with .png or .jpg)
//   intrinsics.json    Open3D PinholeCameraIntrinsic JSON (also accepted: camera_intrinsic.json)
//   trajectory.log     camera-to-world pose per frame, Open3D .log
//   object_poses.log   turntable captures only: the object's true object-to-world pose per frame
//   capture.json       how the capture was made (mode, scale, mesh_to_world, seed, noise)
#include <Eigen/Core>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "mrf3d/geometry/camera_trajectory.h"
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/simulate_capture.h"

namespace mrf3d {

struct CaptureFolder {
  std::filesystem::path root;                      // the folder
  std::vector<std::filesystem::path> depth_files;  // sorted by name
  std::vector<std::filesystem::path> color_files;  // empty, or one per depth file
  PinholeCameraIntrinsic intrinsic;                // from the folder, an override, or the Kinect default
  bool intrinsic_from_file = false;                // false when the Kinect default was assumed
  std::optional<CameraTrajectory> trajectory;      // camera-to-world per frame, when known
  double depth_scale = 1000.0;                     // depth PNG units per metre
};

struct CaptureFolderOverrides {
  std::optional<std::filesystem::path> intrinsics;  // use this intrinsics JSON
  std::optional<std::filesystem::path> trajectory;  // use this trajectory (.log or TUM .txt)
  double depth_scale = 1000.0;                      // depth PNG units per metre
  int max_frames = 0;                               // keep only the first N frames (0 = all)
};

// Lists and checks a capture folder. Throws mrf3d::InputError when the folder or its depth/ folder is missing or
// holds no frame, when colour and depth counts differ, when the trajectory is shorter than the frame list, or when the
// intrinsics do not match the first depth frame's size.
CaptureFolder open_capture_folder(const std::filesystem::path& dir, const CaptureFolderOverrides& overrides = {});

// Name of frame i inside depth/ or color/: "000042.png".
std::string capture_frame_name(int index);

}  // namespace mrf3d

namespace mrf3d {

struct CaptureSummary {
  int frames = 0;             // frames written
  double valid_fraction = 0;  // mean fraction of pixels with a depth measurement
};

// Simulates a capture of `mesh` and writes it as a capture folder at `dir` (atomically: the folder appears complete
// or not at all; an existing folder is replaced). `progress` (optional) is called after each frame.
CaptureSummary write_simulated_capture(const std::filesystem::path& dir, const TriangleMesh& mesh,
                                       const CaptureOptions& options, const CaptureSetup& setup,
                                       const std::string& source_name, const std::function<void()>& progress = {});

}  // namespace mrf3d

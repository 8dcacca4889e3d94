#include "mrf3d/sensor/capture_folder.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "mrf3d/io/camera_trajectory_file.h"
#include "mrf3d/io/pinhole_camera_intrinsic_json.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_image.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::vector<fs::path> list_images(const fs::path& dir, std::initializer_list<const char*> extensions) {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string ext = lower(entry.path().extension().string());
    for (const char* e : extensions)
      if (ext == e) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::optional<fs::path> first_existing(const fs::path& root, std::initializer_list<const char*> names) {
  for (const char* n : names)
    if (fs::exists(root / n)) return root / n;
  return std::nullopt;
}

}  // namespace

std::string capture_frame_name(int index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d.png", index);
  return name;
}

CaptureFolder open_capture_folder(const fs::path& dir, const CaptureFolderOverrides& overrides) {
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "", "not a folder");
  CaptureFolder folder;
  folder.root = dir;
  folder.depth_scale = overrides.depth_scale;
  if (!(overrides.depth_scale > 0)) throw InputError("--depth-scale", "", "must be positive");

  const fs::path depth_dir = dir / "depth";
  if (!fs::is_directory(depth_dir)) throw InputError(dir.string(), "", "has no depth/ folder of depth frames");
  folder.depth_files = list_images(depth_dir, {".png", ".pgm"});
  if (folder.depth_files.empty()) throw InputError(depth_dir.string(), "", "holds no depth frame (.png)");
  if (overrides.max_frames > 0 && folder.depth_files.size() > static_cast<std::size_t>(overrides.max_frames))
    folder.depth_files.resize(overrides.max_frames);

  if (auto color_dir = first_existing(dir, {"color", "image", "rgb"})) {
    folder.color_files = list_images(*color_dir, {".png", ".jpg", ".jpeg"});
    if (overrides.max_frames > 0 && folder.color_files.size() > static_cast<std::size_t>(overrides.max_frames))
      folder.color_files.resize(overrides.max_frames);
    if (folder.color_files.size() != folder.depth_files.size())
      throw InputError(color_dir->string(), "",
                       std::to_string(folder.color_files.size()) + " colour frames for " +
                           std::to_string(folder.depth_files.size()) + " depth frames");
  }

  if (overrides.intrinsics) {
    folder.intrinsic = read_pinhole_camera_intrinsic(*overrides.intrinsics);
    folder.intrinsic_from_file = true;
  } else if (auto path = first_existing(dir, {"intrinsics.json", "camera_intrinsic.json"})) {
    folder.intrinsic = read_pinhole_camera_intrinsic(*path);
    folder.intrinsic_from_file = true;
  } else {
    spdlog::warn("{}: no intrinsics.json; assuming the Kinect/PrimeSense default (640x480, f=525)", dir.string());
  }
  const DepthImage first = read_depth_image(folder.depth_files.front(), folder.depth_scale);
  if (first.width() != folder.intrinsic.width() || first.height() != folder.intrinsic.height())
    throw InputError(folder.depth_files.front().string(), "",
                     "depth frame is " + std::to_string(first.width()) + "x" + std::to_string(first.height()) +
                         " but the camera intrinsics are for " + std::to_string(folder.intrinsic.width()) + "x" +
                         std::to_string(folder.intrinsic.height()));

  std::optional<fs::path> trajectory_path = overrides.trajectory;
  if (!trajectory_path) trajectory_path = first_existing(dir, {"trajectory.log"});
  if (trajectory_path) {
    folder.trajectory = read_camera_trajectory(*trajectory_path);
    if (folder.trajectory->size() < folder.depth_files.size())
      throw InputError(trajectory_path->string(), "",
                       "trajectory has " + std::to_string(folder.trajectory->size()) + " poses for " +
                           std::to_string(folder.depth_files.size()) + " frames");
    folder.trajectory->resize(folder.depth_files.size());
  }
  return folder;
}

namespace {
const char* mode_name(CaptureMode m) {
  switch (m) {
    case CaptureMode::orbit:
      return "orbit";
    case CaptureMode::turntable:
      return "turntable";
    case CaptureMode::views:
      return "views";
  }
  return "?";
}
}  // namespace

CaptureSummary write_simulated_capture(const fs::path& dir, const TriangleMesh& mesh, const CaptureOptions& options,
                                       const CaptureSetup& setup, const std::string& source_name,
                                       const std::function<void()>& progress) {
  CaptureSummary summary;
  write_directory_atomically(dir, [&](const fs::path& tmp) {
    fs::create_directory(tmp / "depth");
    if (options.color) fs::create_directory(tmp / "color");
    double valid = 0;
    simulate_capture(mesh, options, setup, [&](const CapturedFrame& frame) {
      const std::string name = capture_frame_name(frame.index);
      write_depth_image(tmp / "depth" / name, frame.depth, 1000.0);
      if (frame.color) write_color_image(tmp / "color" / name, *frame.color);
      std::size_t n = 0;
      for (std::size_t p = 0; p < frame.depth.size(); ++p) n += frame.depth.data()[p] > 0;
      valid += static_cast<double>(n) / static_cast<double>(frame.depth.size());
      ++summary.frames;
      if (progress) progress();
    });
    summary.valid_fraction = summary.frames ? valid / summary.frames : 0;
    write_pinhole_camera_intrinsic(tmp / "intrinsics.json", options.intrinsic);
    write_camera_trajectory(tmp / "trajectory.log", setup.camera_poses);
    if (options.mode == CaptureMode::turntable) write_camera_trajectory(tmp / "object_poses.log", setup.object_poses);
    nlohmann::json meta;
    meta["format"] = "mrf3d-capture";
    meta["version"] = 1;
    meta["source"] = source_name;
    meta["mode"] = mode_name(options.mode);
    meta["frames"] = summary.frames;
    meta["object_size_m"] = options.object_size;
    meta["scale_m_per_unit"] = setup.scale;
    std::vector<double> m2w(setup.mesh_to_world.data(), setup.mesh_to_world.data() + 16);
    meta["mesh_to_world_column_major"] = m2w;
    meta["seed"] = options.seed;
    meta["noise"] = options.noise;
    meta["depth_scale"] = 1000.0;
    meta["valid_pixel_fraction"] = summary.valid_fraction;
    std::ofstream(tmp / "capture.json") << meta.dump(2) << "\n";
  });
  return summary;
}

}  // namespace mrf3d

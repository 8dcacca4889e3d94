#pragma once
// Camera trajectories (camera-to-world poses). Formats by extension:
//  .log  Open3D / Redwood: per frame a metadata line "i j k" and four rows of the 4×4 pose.
//  .txt  TUM RGB-D: "timestamp tx ty tz qx qy qz qw" per line, '#' comments.
// Reading throws mrf3d::InputError naming the file, line and problem; writing is atomic.
#include <filesystem>
#include <string>
#include <string_view>

#include "mrf3d/geometry/camera_trajectory.h"

namespace mrf3d {

CameraTrajectory read_camera_trajectory(const std::filesystem::path& path);
// format: "log" or "txt" (TUM).
CameraTrajectory parse_camera_trajectory(std::string_view text, std::string_view format, const std::string& source);
// TUM output uses timestamps 0, 1/30, 2/30, ... (frame index / 30 s).
void write_camera_trajectory(const std::filesystem::path& path, const CameraTrajectory& trajectory);

}  // namespace mrf3d

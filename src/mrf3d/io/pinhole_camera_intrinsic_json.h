#pragma once
// Open3D's PinholeCameraIntrinsic JSON: {"width":640,"height":480,"intrinsic_matrix":[fx,0,0,0,fy,0,cx,cy,1]}
// (column-major 3×3). Reading throws mrf3d::InputError naming the file and the problem; writing is atomic.
#include <filesystem>
#include <string>
#include <string_view>

#include "mrf3d/geometry/pinhole_camera_intrinsic.h"

namespace mrf3d {

PinholeCameraIntrinsic read_pinhole_camera_intrinsic(const std::filesystem::path& path);
PinholeCameraIntrinsic parse_pinhole_camera_intrinsic(std::string_view json, const std::string& source);
void write_pinhole_camera_intrinsic(const std::filesystem::path& path, const PinholeCameraIntrinsic& intrinsic);

}  // namespace mrf3d

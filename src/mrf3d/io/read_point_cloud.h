#pragma once
// Reads a point cloud: PLY (vertices; faces ignored) or PCD (DATA ascii, binary, binary_compressed with LZF;
// fields x y z, optional normal_x/normal_y/normal_z, rgb/rgba packed as float or uint32; NaN points of organised
// clouds dropped; a non-finite normal of a kept point becomes zero). Format by extension. Throws
// mrf3d::InputError naming file, position and problem; a cloud with no finite point is an error.
#include <filesystem>
#include <string>
#include <string_view>

#include "mrf3d/geometry/point_cloud.h"

namespace mrf3d {

PointCloud read_point_cloud(const std::filesystem::path& path);

// The same parsers over bytes in memory ("ply" or "pcd"); used by the fuzz targets.
PointCloud parse_point_cloud(std::string_view bytes, std::string_view format, const std::string& source);

}  // namespace mrf3d

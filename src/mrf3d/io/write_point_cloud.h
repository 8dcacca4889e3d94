#pragma once
// Writes a point cloud as PLY (binary little endian, or ascii) or PCD (binary, or ascii), by extension.
// The file appears atomically.
#include <filesystem>

#include "mrf3d/geometry/point_cloud.h"

namespace mrf3d {

void write_point_cloud(const std::filesystem::path& path, const PointCloud& cloud, bool ascii = false);

}  // namespace mrf3d

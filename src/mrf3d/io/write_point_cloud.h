#pragma once
// Writes a point cloud as PLY (binary little endian, or ascii) or PCD v0.7 (binary, ascii, or binary_compressed
// with LZF), by extension. PCD fields: x y z, normal_x normal_y normal_z when the cloud has normals, rgba (U 4,
// packed 0xAARRGGBB with alpha 255) when it has colours. The file appears atomically; throws mrf3d::Error on an
// unknown extension or a failed write.
//   path        .ply or .pcd (case-insensitive)
//   cloud       the points to write
//   ascii       text body instead of binary
//   compressed  PCD only: DATA binary_compressed (ignored for PLY and when ascii is set)
#include <filesystem>

#include "mrf3d/geometry/point_cloud.h"

namespace mrf3d {

void write_point_cloud(const std::filesystem::path& path, const PointCloud& cloud, bool ascii = false,
                       bool compressed = false);

}  // namespace mrf3d

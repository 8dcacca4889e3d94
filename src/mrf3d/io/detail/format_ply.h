#pragma once
// Internal: PLY text/bytes for a vertex set with optional normals, colours and triangles (shared by the mesh and
// point cloud writers). Not part of the public API.
#include <string>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d::io_detail {

// normals/colors: 0 rows to omit; triangles: nullptr for a point cloud. ascii: text body, else binary little endian.
std::string format_ply(const Points3f& vertices, const Points3f& normals, const Colors3u8& colors,
                       const Triangles3i* triangles, bool ascii);

}  // namespace mrf3d::io_detail

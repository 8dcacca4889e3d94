#pragma once
// Internal: the PLY reader shared by read_triangle_mesh and read_point_cloud. Handles ascii, binary little and
// big endian; every scalar type and its intN/uintN/floatN alias; the vertex element (x y z, nx ny nz,
// red green blue) and the face element (list "vertex_indices" or "vertex_index", polygons fan-triangulated);
// other elements and properties are skipped. Not part of the public API.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d::io_detail {

struct PlyData {
  Points3f vertices;                    // N×3 positions (may hold non-finite rows unless rejected)
  Points3f normals;                     // N×3, or 0 rows when the file has no nx ny nz
  Colors3u8 colors;                     // N×3, or 0 rows when the file has no red green blue
  std::vector<std::int32_t> triangles;  // 3 indices per triangle, in range
};

// bytes: the whole file. source: names the input in errors. read_faces: parse the face element (else stop after
// the vertex element). reject_nonfinite: throw on a NaN/infinite vertex coordinate (else keep it).
// Throws mrf3d::InputError("source", "line N" / "byte N", problem) on malformed input.
PlyData parse_ply(std::string_view bytes, const std::string& source, bool read_faces, bool reject_nonfinite);

}  // namespace mrf3d::io_detail

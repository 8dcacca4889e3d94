#pragma once
// Reads a triangle mesh: PLY (ascii, binary little/big endian), OBJ (unknown keywords skipped, polygons
// triangulated as fans, negative indices resolved), OFF, STL (ascii and binary; coincident vertices merged).
// Format chosen by extension (case-insensitive). Vertex normals / colours are kept when the file has them (PLY
// nx ny nz / red green blue; OFF NOFF / COFF; OBJ "v x y z r g b" colours, and vn normals when every face corner
// of a vertex names the same normal). STL vertices are merged when bit-identical (-0 equals +0).
// Throws mrf3d::InputError naming the file, the position (line or byte) and the problem; a mesh with no
// triangles is an error too ("no triangles").
#include <filesystem>
#include <string>
#include <string_view>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

TriangleMesh read_triangle_mesh(const std::filesystem::path& path);

// The same parsers over bytes in memory; `format` is an extension without dot ("ply", "obj", "off", "stl");
// `source` names the input in error messages. Used by read_triangle_mesh and the fuzz targets.
TriangleMesh parse_triangle_mesh(std::string_view bytes, std::string_view format, const std::string& source);

}  // namespace mrf3d

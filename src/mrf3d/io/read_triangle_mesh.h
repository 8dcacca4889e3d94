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

// A mesh with its texture coordinates per triangle corner (seams keep distinct UVs at one vertex).
struct TexturedTriangleMesh {
  TriangleMesh mesh;  // as read_triangle_mesh reads it
  Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor> corner_uv;  // row 3t+k: (u, v) of corner k of triangle
                                                                       // t; 0 rows when the file has none
};

// read_triangle_mesh plus texture coordinates: OBJ "vt" referenced by every face corner ("v/vt", "v/vt/vn"),
// triangulated with the faces. Other formats (and OBJ files where some corner has no vt) give 0 UV rows.
TexturedTriangleMesh read_textured_triangle_mesh(const std::filesystem::path& path);

}  // namespace mrf3d

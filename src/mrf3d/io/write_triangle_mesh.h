#pragma once
// Writes a triangle mesh as PLY (binary little endian by default, or ascii), OBJ, OFF or STL (binary), chosen by
// extension. Normals and colours are written where the format holds them. The file appears atomically.
#include <filesystem>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

void write_triangle_mesh(const std::filesystem::path& path, const TriangleMesh& mesh, bool ascii = false);

}  // namespace mrf3d

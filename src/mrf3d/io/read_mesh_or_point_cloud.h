#pragma once
// Reads a file that may hold a triangle mesh or a bare point cloud (PLY with or without faces, PCD, OBJ, OFF, STL).
#include <filesystem>
#include <optional>

#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

struct MeshOrPointCloud {
  std::optional<TriangleMesh> mesh;  // set when the file has triangles
  PointCloud cloud;                  // set when it has none (PCD, PLY without faces)
};

// Throws mrf3d::InputError naming the file and the problem.
MeshOrPointCloud read_mesh_or_point_cloud(const std::filesystem::path& path);

}  // namespace mrf3d

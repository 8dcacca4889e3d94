#include "mrf3d/geometry/triangle_mesh.h"

#include <string>

#include "mrf3d/geometry/validate.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

TriangleMesh::TriangleMesh(Points3f vertices, Triangles3i triangles)
    : vertices_(std::move(vertices)), triangles_(std::move(triangles)) {
  require_finite(vertices_, "mesh vertex");
  const std::int32_t n = static_cast<std::int32_t>(vertices_.rows());
  for (Eigen::Index t = 0; t < triangles_.rows(); ++t)
    for (int k = 0; k < 3; ++k)
      if (triangles_(t, k) < 0 || triangles_(t, k) >= n)
        throw Error("triangle " + std::to_string(t) + " has vertex index " + std::to_string(triangles_(t, k)) +
                    " out of range (mesh has " + std::to_string(n) + " vertices)");
}

void TriangleMesh::set_vertex_normals(Points3f normals) {
  require_rows(normals.rows(), num_vertices(), "vertex normals");
  vertex_normals_ = std::move(normals);
}

void TriangleMesh::set_vertex_colors(Colors3u8 colors) {
  require_rows(colors.rows(), num_vertices(), "vertex colours");
  vertex_colors_ = std::move(colors);
}

}  // namespace mrf3d

#pragma once
// TriangleMesh: vertices, triangles and optional per-vertex normals and colours. Invariants (checked on
// construction): finite coordinates, indices in range. Attributes are either empty or one row per vertex.
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

class TriangleMesh {
 public:
  TriangleMesh() = default;
  // Throws mrf3d::Error if an index is out of range or a coordinate is not finite.
  TriangleMesh(Points3f vertices, Triangles3i triangles);

  const Points3f& vertices() const noexcept { return vertices_; }
  const Triangles3i& triangles() const noexcept { return triangles_; }
  const Points3f& vertex_normals() const noexcept { return vertex_normals_; }
  const Colors3u8& vertex_colors() const noexcept { return vertex_colors_; }
  bool has_vertex_normals() const noexcept { return vertex_normals_.rows() > 0; }
  bool has_vertex_colors() const noexcept { return vertex_colors_.rows() > 0; }

  // Attribute setters; throw mrf3d::Error unless the row count equals num_vertices() (or is 0, to clear).
  void set_vertex_normals(Points3f normals);
  void set_vertex_colors(Colors3u8 colors);

  Eigen::Index num_vertices() const noexcept { return vertices_.rows(); }
  Eigen::Index num_triangles() const noexcept { return triangles_.rows(); }
  bool empty() const noexcept { return triangles_.rows() == 0; }

 private:
  Points3f vertices_;        // N×3 positions
  Triangles3i triangles_;    // M×3 indices into vertices_, counter-clockwise seen from outside
  Points3f vertex_normals_;  // N×3 unit normals, or 0 rows
  Colors3u8 vertex_colors_;  // N×3 RGB, or 0 rows
};

}  // namespace mrf3d

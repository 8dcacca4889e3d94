#pragma once
// Geodesic distances on a triangle mesh (CGAL's heat method, Crane et al. 2013, on the intrinsic Delaunay
// triangulation). Used for the seed's error measure: the geodesic distance on the rest mesh between the predicted
// and the true grasp point (seed §4.5).
#include <memory>
#include <vector>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// Precomputes the heat-method factorisation once; then distances from any source vertex are one pair of sparse
// solves. Accuracy: the heat method is an approximation (on a regular flat sheet within ~2% of the exact distance
// away from the source; see tests/garment). Vertices not connected to the source get +infinity. Triangles that
// would make the mesh non-manifold are left out of the surface (counted in skipped_triangles()).
class GeodesicDistances {
 public:
  // mesh: the surface (any units; distances come out in the same units). Throws mrf3d::Error for an empty mesh.
  explicit GeodesicDistances(const TriangleMesh& mesh);
  ~GeodesicDistances();
  GeodesicDistances(const GeodesicDistances&) = delete;
  GeodesicDistances& operator=(const GeodesicDistances&) = delete;

  // Distances from `source` (vertex index) to every vertex, num_vertices() entries. Throws mrf3d::Error for an
  // index out of range. Not thread-safe (CGAL's solver keeps state): one object per thread.
  std::vector<double> from(int source) const;
  // Distance between two vertices.
  double between(int a, int b) const { return from(a)[static_cast<std::size_t>(b)]; }

  int skipped_triangles() const noexcept { return skipped_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;  // per connected part: a CGAL Surface_mesh and its heat-method solver
  int skipped_ = 0;             // triangles left out (non-manifold)
};

// One-shot form: distances from `source` to every vertex of `mesh` (see GeodesicDistances).
std::vector<double> compute_geodesic_distances(const TriangleMesh& mesh, int source);

}  // namespace mrf3d

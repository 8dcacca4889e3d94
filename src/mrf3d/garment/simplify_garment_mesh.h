#pragma once
// Coarsening of a garment mesh for simulation (CGAL edge-collapse simplification, Lindstrom–Turk cost and
// placement), with the map from the coarse vertices back to the rest mesh.
#include <vector>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// A coarse copy of a mesh.
struct SimplifiedMesh {
  TriangleMesh mesh;         // coarse mesh, same frame and units
  std::vector<int> to_rest;  // coarse vertex → nearest vertex of the input mesh
};

// mesh: the rest mesh; max_vertices: target. Meshes with at most max_vertices vertices come back unchanged (with
// the identity map). Faces that would make the surface non-manifold are left out before collapsing. Throws
// mrf3d::Error if max_vertices < 4 or the result is empty.
SimplifiedMesh simplify_garment_mesh(const TriangleMesh& mesh, int max_vertices);

}  // namespace mrf3d

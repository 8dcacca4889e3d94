#pragma once
// A UV map for a mesh without texture coordinates: CGAL's ARAP parameterisation (Liu et al. 2008, the seed's
// "Global/Local mapping", §4.4.1), one chart per connected part.
#include <vector>

#include "mrf3d/garment/read_garment_mesh.h"

namespace mrf3d {

// A parameterisation: corner UVs (3 rows per triangle) and the chart of every triangle.
struct MeshParameterization {
  CornerUVs corner_uv;            // (u, v) per triangle corner; rows of triangles in no chart are NaN
  std::vector<int> chart;         // triangle → chart index, or -1 (its part could not be parameterised)
  int charts = 0;                 // number of charts
  std::vector<int> failed_parts;  // parts that are not topological disks (ARAP needs one border loop, genus 0)
};

// Parameterises every connected part of `mesh` that is a topological disk with CGAL's ARAP parameterizer
// (free border, as-rigid-as-possible: near-isometric, so UV area ≈ surface area). Parts that are not disks are
// listed in failed_parts and their triangles get chart -1; the caller chooses a fallback.
MeshParameterization parameterize_mesh(const TriangleMesh& mesh);

}  // namespace mrf3d

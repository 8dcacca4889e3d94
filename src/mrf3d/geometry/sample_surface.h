#pragma once
// Uniform random samples on a mesh surface (area-weighted triangle choice, uniform barycentrics).
#include <vector>

#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

// Inputs:
//   mesh   triangles to sample; zero-area triangles are never chosen
//   count  number of samples, ≥ 0
//   rng    draws one 64-bit seed; blocks of samples then use derive_rng(seed, block), so the output depends only
//          on the generator's state, not on thread scheduling
// Output: count×3 points, uniformly distributed over the surface area.
// Throws mrf3d::Error if count < 0 or the mesh has no triangles or zero total area.
Points3f sample_surface(const TriangleMesh& mesh, int count, Rng& rng);

// The area table sample_surface builds, for sampling one mesh several times (and its area) without rebuilding it.
struct SurfaceAreaTable {
  std::vector<double> cumulative;  // per triangle: twice the area of triangles 0..t (summed in triangle order)
  double total = 0;                // cumulative.back(): twice the surface area
  std::vector<int> guide;          // bucket b of [0, total): the first triangle a draw in it can pick
};

// Inputs: mesh (any; no triangles gives an empty table with total 0).
// Output: its area table; table.total / 2 is the area, summed exactly as a loop over 0.5·‖(b − a) × (c − a)‖ in
//   triangle order would (halving is exact).
SurfaceAreaTable surface_area_table(const TriangleMesh& mesh);

// As sample_surface(mesh, count, rng), with the mesh's table; the same samples for the same rng state.
// Throws as sample_surface, and mrf3d::Error if the table is not the mesh's (a different triangle count).
Points3f sample_surface(const TriangleMesh& mesh, const SurfaceAreaTable& table, int count, Rng& rng);

}  // namespace mrf3d

#pragma once
// Uniform random samples on a mesh surface (area-weighted triangle choice, uniform barycentrics).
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

}  // namespace mrf3d

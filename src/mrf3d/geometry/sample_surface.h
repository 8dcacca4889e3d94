#pragma once
// Uniform random samples on a mesh surface (area-weighted triangle choice, uniform barycentrics).
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

// `count` points; throws mrf3d::Error if the mesh has zero area.
Points3f sample_surface(const TriangleMesh& mesh, int count, Rng& rng);

}  // namespace mrf3d

#pragma once
// A shaded colour frame for a DepthRender: Lambertian shading with a head light, using the mesh's vertex colours
// (interpolated per hit triangle, flat) or a neutral grey; misses are black.
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/raycasting_scene.h"

namespace mrf3d {

ColorImage shade_color(const DepthRender& render, const TriangleMesh& mesh);

}  // namespace mrf3d

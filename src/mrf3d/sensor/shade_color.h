#pragma once
// A shaded colour frame for a DepthRender: Lambertian shading with a head light (a point light at the camera
// centre, so cos = angle between the pixel's ray and the normal), colour = base · (0.2 + 0.8 · max(0, cos)).
// The base colour is the mean of the hit triangle's three vertex colours (flat per triangle) when the mesh has
// vertex colours, else grey 180. Misses are black.
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/raycasting_scene.h"

namespace mrf3d {

// render: a view of `mesh` (its intrinsic gives the rays); mesh: the mesh the render's triangle ids index.
// Returns a 3-channel RGB image of the render's size. Throws mrf3d::InputError if the render's images do not
// match its intrinsic or a triangle id is out of range for the mesh.
ColorImage shade_color(const DepthRender& render, const TriangleMesh& mesh);

}  // namespace mrf3d

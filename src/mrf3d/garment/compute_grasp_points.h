#pragma once
// Grasp points of a garment (seed §4.4.1, Fig. 4.9): the garment is unwrapped to a UV map, the map is sampled
// uniformly in physical size, and each sample's nearest vertex becomes a grasp point.
#include <string>
#include <vector>

#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/read_garment_mesh.h"

namespace mrf3d {

// Which grasp points are kept.
enum class GraspSymmetry {
  none,     // all of them
  quarter,  // garments symmetric front/back and left/right: one quarter (seed: 68 points per garment)
};

// Parameters of compute_grasp_points.
struct GraspPointOptions {
  double spacing = 0.05;                            // grid spacing of the samples on the surface [m]
  GraspSymmetry symmetry = GraspSymmetry::quarter;  // which points are kept
  std::uint64_t seed = 0;                           // only for the surface fallback (no UV map possible)
};

// Grasp points and how they were found.
struct GraspPointResult {
  std::vector<GraspPoint> points;  // kept grasp points, distinct vertices, in chart / row order
  std::string uv_source;           // "file" (the mesh's own UVs), "arap" (CGAL ARAP), "surface" (see below)
  int charts = 0;                  // UV charts sampled
  int all_points = 0;              // grasp points before the symmetry selection
  Eigen::Vector3f centre;          // area centroid: the symmetry planes x = centre.x and z = centre.z pass here
};

// garment: a prepared rest mesh (read_garment_mesh), with or without corner UVs.
// UV map: the garment's own corner UVs if it has them, else CGAL's ARAP parameterisation of each disk-like part;
// charts are the connected parts of the UV map (triangles sharing an edge with the same UVs). Each chart is scaled
// to physical size (by sqrt(surface area / UV area)), a square grid of `spacing` centred on its box is laid over it,
// and every grid node inside a UV triangle is mapped to the surface by its barycentric coordinates; its nearest mesh
// vertex is a grasp point (one per vertex). Parts that have no UVs and are not disks fall back to even sampling on the
// surface itself (dart throwing with radius 0.84 × spacing, the same density, over seeded area-uniform samples;
// uv_source "surface"). CGAL ARAP needs a disk; garments (tubes: several border loops) get charts only from their own
// UVs. Symmetry quarter: the garment's mirror planes are taken as x = centre.x (left/right) and z = centre.z
// (front/back) — the y-up convention of the garment files (SMPL, Blender, CLO exports); points with x and z at or
// above the planes (within spacing/4) are kept.
// Throws mrf3d::Error if spacing is not positive or gives more than 100000 samples, or no point is found.
GraspPointResult compute_grasp_points(const GarmentMesh& garment, const GraspPointOptions& options);

}  // namespace mrf3d

#pragma once
// Marching cubes (Lorensen & Cline 1987) over a dense signed distance grid, and the grid's zero-crossing points.
// Grid layout: flat arrays, x fastest, then y, then z; sample (i,j,k) lies at first_sample + (i,j,k)·spacing.
// Inside is value < 0. A cube is polygonised only when all 8 of its samples are observed (weight > 0); vertices
// sit on cube edges (one per crossed edge, shared by the cubes around it), placed by linear interpolation, with
// normals from the central-difference gradient of the grid. Triangles are counter-clockwise seen from outside
// (from the positive side). Runs in parallel over z slabs (TBB); output is deterministic.
#include <Eigen/Core>
#include <cstdint>

#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// A read-only view of a signed distance grid. Exactly one of values_f32 / values_i16 is set.
struct SdfGridView {
  Eigen::Vector3i dims{0, 0, 0};             // samples along x, y, z
  Eigen::Vector3f first_sample{0, 0, 0};     // world position of sample (0,0,0)
  float spacing = 1.0f;                      // distance between neighbouring samples
  const float* values_f32 = nullptr;         // dims.prod() signed distances, or null
  const std::int16_t* values_i16 = nullptr;  // dims.prod() fixed-point signed distances, or null
  float i16_scale = 1.0f;                    // value = values_i16[n] · i16_scale
  const std::uint16_t* weights = nullptr;    // dims.prod() weights, 0 = unobserved; null = all observed
  const std::uint8_t* colors = nullptr;      // 3·dims.prod() RGB bytes per sample, or null (no colours)
  int brick_size = 0;                        // > 0: `bricks` flags brick_size³ blocks of samples
  const std::uint8_t* bricks = nullptr;      // per block (x fastest), 0 = no observed sample inside; or null
  float max_edge_jump = 0;                   // > 0: skip cubes with a crossed edge whose values differ by more
                                             // (a truncated SDF's ±1 "skirts" at silhouettes are not surface)
};

// Polygonises the zero level set of `grid`.
// Inputs:  grid  the view (see SdfGridView); throws mrf3d::Error if it is inconsistent (no values, dims < 0,
//                non-positive spacing, bricks without a brick size).
// Output:  a mesh in world coordinates with unit vertex normals (pointing to the positive side) and, when
//          grid.colors is set, vertex colours interpolated along the edges. Vertices are deduplicated per edge
//          and every vertex is used by a triangle.
TriangleMesh marching_cubes(const SdfGridView& grid);

// The zero crossings of `grid`: one point per grid edge whose two samples are observed and differ in sign
// (value < 0 versus value >= 0), linearly interpolated, with the interpolated unit gradient as normal and
// colours when grid.colors is set. Same ordering as marching_cubes' vertex candidates; throws like it.
PointCloud extract_zero_crossings(const SdfGridView& grid);

}  // namespace mrf3d

#pragma once
// Feature extraction for a hanging garment (seed §4.3.2, Algorithm 3). The garment's vertical extent (highest to
// lowest surface point) is cut into N equal layers; the cylinder's axis is the vertical line through the mean of
// the surface points in the top layer (the held point sits above the centre of gravity); the radius r_m is the
// largest horizontal distance of a surface point from the axis; each layer is cut into R uniform rings up to r_m
// and Φ sectors; a cell's bit is 1 when its centre is inside the surface.
//
// "Inside" follows what a turntable capture can know: a point is inside when no view can see it, i.e. it is
// behind the surface in every horizontal direction. From a TSDF: the voxel holding the cell centre is observed
// with SDF ≤ 0 (the seed's test), or it is unobserved and each of `inside_rays` horizontal rays from it meets an
// observed voxel with SDF ≤ 0 before it leaves the cylinder (the interior of a closed garment, which the
// truncated SDF never reaches). From a mesh: each of the horizontal rays hits the mesh (the same test on the
// exact surface; a zero-thickness sheet has no interior). Both use the same cell geometry.
#include <Eigen/Core>

#include "mrf3d/garment/garment_code.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/tsdf_volume.h"

namespace mrf3d {

struct GarmentFeatureOptions {
  GarmentCodeLayout layout;  // N × R × Φ (seed: 16 × 16 × 16 = 4096 bits)
  int inside_rays = 8;       // horizontal directions of the inside test
  int mesh_samples = 20000;  // surface samples of a mesh for its extent and axis (area-uniform, fixed seed)
};

// The code and the cylinder it was read on (garment frame: z up).
struct GarmentFeature {
  GarmentCode code;            // layout.words() words
  Eigen::Vector2f axis{0, 0};  // (x, y) of the cylinder axis
  float top = 0, bottom = 0;   // z of the highest and lowest surface point
  float radius = 0;            // r_m
  int inside_cells = 0;        // number of 1 bits
};

// Inputs: `mesh` in the garment frame (metres, z up, e.g. a database entry's hanging mesh). Output: its feature.
// Throws mrf3d::Error if the mesh is empty or degenerate (zero height or radius) or an option is out of range.
GarmentFeature compute_mesh_feature(const TriangleMesh& mesh, const GarmentFeatureOptions& options = {});

// Inputs: `volume` a fused TSDF (world frame); `world_to_garment` the rigid map into the garment frame (z up).
// Output: its feature. Throws mrf3d::Error if the volume holds no surface or an option is out of range.
// Cost: the surface points (the volume's zero crossings, as extract_point_cloud() finds them) are found only in
// updated bricks with a vectorised edge test and without normals; voxels are read from the raw arrays; rays skip
// never-updated bricks. ~2 ms at 128 voxels/m (1 × 2 × 2 m), ~30 ms at the seed's 384 (see mrf3d-bench garment).
GarmentFeature compute_volume_feature(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment,
                                      const GarmentFeatureOptions& options = {});

// The definition compute_volume_feature implements, written the plain way: the cylinder from every point of
// volume.extract_point_cloud() (all zero crossings, with normals), then the cells through the checked voxel
// accessors. Same inputs, output (bit for bit) and errors; 5–10× slower. For tests and the benchmark only.
GarmentFeature compute_volume_feature_reference(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment,
                                                const GarmentFeatureOptions& options = {});

}  // namespace mrf3d

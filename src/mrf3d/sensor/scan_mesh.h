#pragma once
// The simulated "user-captured model" (issue 2, `mrf3d scan`): K noisy partial views of a mesh at a physical size,
// fused in a TSDF volume, extracted by marching cubes and mapped back into the source mesh's own frame and units —
// incomplete, noisy and sampled differently from its source. Retrieval queries are made this way.
#include <cstdint>
#include <functional>

#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/kinect_noise_model.h"

namespace mrf3d {

struct ScanOptions {
  int views = 3;                     // partial views
  double object_size = 0.3;          // longest side of the physical object [m]
  double voxel_size = 0;             // TSDF voxel [m]; 0 = max(object_size / 160, 1.5 mm)
  bool noise = true;                 // Kinect noise model on
  KinectNoiseOptions noise_options;  // its parameters
  bool track = false;                // ICP tracking instead of the simulated poses
  std::uint64_t seed = 0;            // viewpoints and noise
};

struct ScanResult {
  TriangleMesh mesh;          // the fused scan in the source mesh's frame and units
  double valid_fraction = 0;  // mean fraction of pixels with depth
  double voxel_size = 0;      // TSDF voxel used [m]
};

// Throws mrf3d::Error if the mesh is empty or degenerate, or the views see nothing. `progress` is called twice per
// view (captured, fused).
ScanResult scan_mesh(const TriangleMesh& mesh, const ScanOptions& options, const std::function<void()>& progress = {});

}  // namespace mrf3d

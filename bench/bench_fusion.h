#pragma once
// The fusion benchmark: TSDF integration frames per second for mrf3d::TsdfVolume and Open3D 0.16's
// UniformTSDFVolume on identical synthetic frames, ray-cast frames per second, and the Chamfer distance between
// the two libraries' meshes.

namespace mrf3d::bench {

struct FusionBenchOptions {
  int frames = 30;        // depth frames integrated per volume (mrf3d and Open3D on the 256³ volume)
  int open3d_frames = 4;  // frames for Open3D on the large volume (it updates every voxel: slow)
  int threads = 0;        // worker threads (TBB and OpenMP); 0 = all cores
  bool json = false;      // print one JSON object instead of a table
};

// Runs the benchmark and prints its figures to stdout. Returns the process exit code.
// JSON: {"volumes":[{"name","dims","voxel_size_m","truncation_m","mrf3d_fps","open3d_fps","ratio",
//        "chamfer_vs_open3d_m",...}],"raycast_fps","frames","threads",...}; Open3D fields are null without it.
int run_fusion_bench(const FusionBenchOptions& options);

}  // namespace mrf3d::bench

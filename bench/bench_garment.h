#pragma once
// The garment recognition benchmark: database scan throughput of the rotation-invariant Hamming distance (plain and
// weighted, one core and all cores, a cache-resident and a large database), feature extraction time (mesh and
// TSDF), and the reconstruction time of a hanging garment at the seed's rig (300 frames, 384 × 768 × 768 voxels).

#include <string>
#include <vector>

namespace mrf3d::bench {

struct GarmentBenchOptions {
  int small_db = 1024;          // codes of the cache-resident database (a few garments × 68 grasp points × materials)
  int large_db = 200000;        // codes of the large database (100 MB)
  int queries = 16;             // queries per scan measurement
  int frames = 300;             // reconstruction frames (0 = skip the reconstruction)
  bool known_rotation = false;  // reconstruct with the turntable's rotation instead of ICP
  double voxels_per_metre = 384;  // TSDF resolution; the volume is 1 × 2 × 2 m (seed §4.5.3: 384; the eval: 128)
  int feature_reps = 20;          // repetitions of the volume feature timing (median reported)
  std::vector<std::string> code_indexes;  // real code databases (HammingIndex files): scanned leave-one-out too
  std::string metric = "both";            // the scans' metric: plain, weighted or both
  bool json = false;                      // print one JSON object
};

// Runs the benchmark and prints its figures to stdout. Returns the process exit code.
int run_garment_bench(const GarmentBenchOptions& options);

}  // namespace mrf3d::bench

// mrf3d-bench: benchmarks that print measured figures. One subcommand per benchmark.
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>

#include "bench_fusion.h"

int main(int argc, char** argv) {
  CLI::App app{"mrf3d-bench: measured figures for mrf3d (and its peers where available)"};
  app.require_subcommand(1);

  mrf3d::bench::FusionBenchOptions fusion;
  CLI::App* fusion_cmd = app.add_subcommand("fusion", "TSDF integration / ray casting vs Open3D UniformTSDFVolume");
  fusion_cmd->add_option("--frames", fusion.frames, "frames to integrate per volume")->check(CLI::Range(1, 10000));
  fusion_cmd->add_option("--open3d-frames", fusion.open3d_frames, "frames for Open3D on the large volume")
      ->check(CLI::Range(1, 10000));
  fusion_cmd->add_option("--threads", fusion.threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
  fusion_cmd->add_flag("--json", fusion.json, "print one JSON object");

  CLI11_PARSE(app, argc, argv);
  try {
    if (fusion_cmd->parsed()) return mrf3d::bench::run_fusion_bench(fusion);
  } catch (const std::exception& e) {
    std::cerr << "mrf3d-bench: " << e.what() << "\n";
    return 1;
  }
  return 2;
}

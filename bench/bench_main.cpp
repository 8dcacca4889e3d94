// mrf3d-bench: benchmarks that print measured figures. One subcommand per benchmark.
#include <CLI/CLI.hpp>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>

#include "bench_fusion.h"
#include "bench_garment.h"
#include "bench_restore.h"
#include "bench_retrieval.h"
#include "bench_rtf_pairwise.h"
#include "mrf3d/util/retain_freed_memory.h"

int main(int argc, char** argv) {
  mrf3d::retain_freed_memory();  // as the CLI: buffers freed and reallocated per iteration stay mapped
  CLI::App app{"mrf3d-bench: measured figures for mrf3d (and its peers where available)"};
  app.require_subcommand(1);

  mrf3d::bench::FusionBenchOptions fusion;
  CLI::App* fusion_cmd = app.add_subcommand("fusion", "TSDF integration / ray casting vs Open3D UniformTSDFVolume");
  fusion_cmd->add_option("--frames", fusion.frames, "frames to integrate per volume")->check(CLI::Range(1, 10000));
  fusion_cmd->add_option("--open3d-frames", fusion.open3d_frames, "frames for Open3D on the large volume")
      ->check(CLI::Range(1, 10000));
  fusion_cmd->add_option("--threads", fusion.threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
  fusion_cmd->add_flag("--json", fusion.json, "print one JSON object");

  mrf3d::bench::GarmentBenchOptions garment;
  CLI::App* garment_cmd = app.add_subcommand("garment", "Garment codes: Hamming scan, features, reconstruction time");
  garment_cmd->add_option("--small-db", garment.small_db, "codes of the cache-resident database")
      ->check(CLI::Range(0, 100000000));
  garment_cmd->add_option("--large-db", garment.large_db, "codes of the large database")
      ->check(CLI::Range(0, 100000000));
  garment_cmd->add_option("--queries", garment.queries, "queries per scan")->check(CLI::Range(1, 100000));
  garment_cmd->add_option("--frames", garment.frames, "reconstruction frames (0 = skip)")->check(CLI::Range(0, 10000));
  garment_cmd->add_flag("--known-rotation", garment.known_rotation, "reconstruct with the known turntable rotation");
  garment_cmd->add_flag("--json", garment.json, "print one JSON object");
  garment_cmd->add_option("--metric", garment.metric, "the scans' metric (profiling one path)")
      ->check(CLI::IsMember({"plain", "weighted", "both"}));
  garment_cmd->add_option("--voxels-per-metre", garment.voxels_per_metre, "TSDF resolution (volume 1 x 2 x 2 m)")
      ->check(CLI::Range(8.0, 1024.0));
  garment_cmd
      ->add_option("--codes", garment.code_indexes,
                   "real code databases (HammingIndex files, e.g. eval garment's --code-cache): every 8th "
                   "code, turned, is a query against the others")
      ->delimiter(',');
  garment_cmd->add_option("--feature-reps", garment.feature_reps, "volume feature timing repetitions")
      ->check(CLI::Range(1, 10000));
  mrf3d::bench::RestoreBenchOptions restore;
  CLI::App* restore_cmd =
      app.add_subcommand("restore", "EPLL denoising (every named method) vs OpenCV fastNlMeansDenoising");
  restore_cmd->add_option("--prior", restore.prior, "GMM patch prior (.gmm); default $MRF3D_PRIOR");
  restore_cmd->add_option("--data", restore.data, "shared data root (default $MRF3D_DATA)");
  restore_cmd->add_option("--sigma", restore.sigmas, "noise levels on the 0-255 scale")->delimiter(',');
  restore_cmd->add_option("--methods", restore.methods, "EPLL methods (default exact)")->delimiter(',');
  restore_cmd->add_option("--set12", restore.set12_images, "first N Set12 images")->check(CLI::Range(0, 12));
  restore_cmd->add_option("--bsd68", restore.bsd68_images, "first N BSD68 images")->check(CLI::Range(0, 68));
  restore_cmd->add_option("--crop", restore.crop, "centre-crop images to at most SxS (0 = whole)")
      ->check(CLI::Range(0, 100000));
  restore_cmd->add_option("--one-core-size", restore.one_core_size, "side of the one-core timing image (0 = skip)")
      ->check(CLI::Range(0, 512));
  restore_cmd->add_option("--nlm-h-factor", restore.nlm_h_factor, "fastNlMeansDenoising h = factor * sigma")
      ->check(CLI::PositiveNumber);
  restore_cmd->add_option("--threads", restore.threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));
  restore_cmd->add_option("--seed", restore.seed, "noise seed");
  restore_cmd->add_flag("--json", restore.json, "print one JSON object");
  restore_cmd->add_flag("--filters", restore.filters,
                        "instead: one-core timings of the guided filter, cost-volume filter and FFT x-step");

  mrf3d::bench::RetrievalBenchOptions retrieval;
  CLI::App* retrieval_cmd = app.add_subcommand(
      "retrieval", "SISI query features per query (wall, CPU) and a hash of them, with an RTF index's settings");
  retrieval_cmd->add_option("--index", retrieval.index, "RTF index (mrf3d index build)")->required();
  retrieval_cmd->add_option("--queries", retrieval.queries, "query folder, one sub-folder per category")->required();
  retrieval_cmd->add_option("--reps", retrieval.reps, "timing repetitions per query")->check(CLI::Range(1, 1000));
  retrieval_cmd->add_option("--threads", retrieval.threads, "worker threads (0 = all cores)")
      ->check(CLI::Range(0, 1024));
  retrieval_cmd->add_option("--seed", retrieval.seed, "as eval retrieval --seed");
  retrieval_cmd->add_flag("--json", retrieval.json, "print one JSON object with the per-query figures");

  mrf3d::bench::RtfPairwiseBenchOptions pairwise;
  CLI::App* pairwise_cmd = app.add_subcommand(
      "rtf-pairwise", "Diagnosis: matched-point consistency over query edges, relevant vs irrelevant candidates");
  pairwise_cmd->add_option("--index", pairwise.index, "RTF index")->required();
  pairwise_cmd->add_option("--db", pairwise.db, "database folder the index was built from")->required();
  pairwise_cmd->add_option("--queries", pairwise.queries, "query folder")->required();
  pairwise_cmd->add_option("--cache", pairwise.cache, "database features cache (written when missing)");
  pairwise_cmd->add_option("--top", pairwise.top, "unary candidates per query")->check(CLI::Range(2, 100000));
  pairwise_cmd->add_option("--dense-points", pairwise.dense_points, "the build's --dense-points")
      ->check(CLI::Range(0, 1000000));
  pairwise_cmd->add_option("--dense-scales", pairwise.dense_scales, "the build's --dense-scales")
      ->check(CLI::Range(1, 100));
  pairwise_cmd->add_option("--build-seed", pairwise.build_seed, "the build's --seed");
  pairwise_cmd->add_option("--train-scans", pairwise.train_scans, "the build's --train-scans (matched too)")
      ->check(CLI::Range(0, 64));
  pairwise_cmd->add_option("--seed", pairwise.seed, "eval retrieval's --seed");
  pairwise_cmd
      ->add_option("--support-radius", pairwise.support_radius,
                   "spin-image support (units of the keypoint scale) of the exact matchers' descriptors "
                   "(0 = the index's)")
      ->check(CLI::Range(0.0, 100.0));
  pairwise_cmd->add_option("--threads", pairwise.threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));

  CLI11_PARSE(app, argc, argv);
  try {
    if (fusion_cmd->parsed()) return mrf3d::bench::run_fusion_bench(fusion);
    if (garment_cmd->parsed()) return mrf3d::bench::run_garment_bench(garment);
    if (restore_cmd->parsed()) return mrf3d::bench::run_restore_bench(restore);
    if (retrieval_cmd->parsed()) return mrf3d::bench::run_retrieval_bench(retrieval);
    if (pairwise_cmd->parsed()) return mrf3d::bench::run_rtf_pairwise_bench(pairwise);
  } catch (const std::exception& e) {
    std::cerr << "mrf3d-bench: " << e.what() << "\n";
    return 1;
  }
  return 2;
}

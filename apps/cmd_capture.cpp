// mrf3d capture: simulated depth-sensor capture of a mesh into a capture folder.
#include <map>

#include "cli_common.h"
#include "cli_parse.h"
#include "mrf3d/io/pinhole_camera_intrinsic_json.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/sensor/capture_folder.h"
#include "mrf3d/util/progress_bar.h"

namespace mrf3d::cli {

void register_capture(Registration r) {
  struct Args {
    std::string mesh, out, mode = "orbit", pivot, intrinsics;
    int frames = 0;
    double size = 0.3, distance = 0, elevation = 20;
    bool no_noise = false, no_color = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand("capture", "Render noisy depth-sensor frames of a mesh along a trajectory");
  sub->add_option("mesh", args->mesh, "Mesh to capture (PLY, OBJ, OFF, STL)")->required();
  sub->add_option("--out", args->out, "Output capture folder (depth/, color/, intrinsics.json, trajectory.log)")
      ->required();
  sub->add_option("--mode", args->mode, "orbit (hand-held), turntable (fixed camera, rotating object), views (random)")
      ->check(CLI::IsMember({"orbit", "turntable", "views"}));
  sub->add_option("--frames", args->frames, "Frames (orbit: 60, turntable: 300) or views (views: 4)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--size", args->size, "Physical length of the object's longest side [m]; 0 = mesh units are metres")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--distance", args->distance, "Camera distance from the object centre [m]; 0 = automatic")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--elevation", args->elevation, "Camera elevation above the horizontal [deg] (orbit, turntable)");
  sub->add_option("--pivot", args->pivot, "Turntable axis point x,y,z in the world frame [m] (default: object centre)");
  sub->add_option("--intrinsics", args->intrinsics, "Camera intrinsics JSON (default Kinect 640x480, f=525)");
  sub->add_flag("--no-noise", args->no_noise, "Noise-free depth");
  sub->add_flag("--no-color", args->no_color, "Do not render colour frames");
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      CaptureOptions options;
      static const std::map<std::string, std::pair<CaptureMode, int>> modes{
          {"orbit", {CaptureMode::orbit, 60}},
          {"turntable", {CaptureMode::turntable, 300}},
          {"views", {CaptureMode::views, 4}}};
      options.mode = modes.at(args->mode).first;
      options.frames = args->frames > 0 ? args->frames : modes.at(args->mode).second;
      options.object_size = args->size;
      options.distance = args->distance;
      options.elevation_deg = args->elevation;
      if (!args->pivot.empty()) options.pivot = parse_vector3(args->pivot, "--pivot");
      if (!args->intrinsics.empty()) options.intrinsic = read_pinhole_camera_intrinsic(args->intrinsics);
      options.noise = !args->no_noise;
      options.color = !args->no_color;
      options.seed = common.seed;
      const TriangleMesh mesh = read_triangle_mesh(args->mesh);
      const CaptureSetup setup = naming_input(args->mesh, [&] { return plan_capture(mesh, options); });
      ProgressBar bar("capture", setup.camera_poses.size());
      const CaptureSummary summary =
          write_simulated_capture(args->out, mesh, options, setup, args->mesh, [&] { bar.advance(); });
      print_result(common, {{"out", args->out},
                            {"mode", args->mode},
                            {"frames", summary.frames},
                            {"scale_m_per_unit", setup.scale},
                            {"valid_pixel_fraction", summary.valid_fraction}});
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

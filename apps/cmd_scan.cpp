// mrf3d scan: the "user-captured model" — K noisy partial views of a mesh, fused, in the mesh's own frame and units.
#include <chrono>
#include <optional>

#include "cli_common.h"
#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/io/write_point_cloud.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/sensor/scan_mesh.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"

namespace mrf3d::cli {

void register_scan(Registration r) {
  struct Args {
    std::string mesh, out;
    int views = 3;
    double size = 0.3, voxel = 0;
    bool no_noise = false, track = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand(
      "scan",
      "Simulate a user scan: capture K noisy partial views of a mesh and fuse them (written in the mesh's frame)");
  sub->add_option("--mesh", args->mesh, "Source mesh (PLY, OBJ, OFF, STL)")->required();
  sub->add_option("--out", args->out, "Output scan: mesh (.ply .obj .off .stl) or point cloud (.pcd)")->required();
  sub->add_option("--views", args->views, "Number of partial views")->check(CLI::Range(1, 1000));
  sub->add_option("--size", args->size, "Physical length of the object's longest side [m]")->check(CLI::PositiveNumber);
  sub->add_option("--voxel", args->voxel, "TSDF voxel size [m] (default: size / 160, at least 1.5 mm)")
      ->check(CLI::NonNegativeNumber);
  sub->add_flag("--no-noise", args->no_noise, "Noise-free depth (geometry of the views only)");
  sub->add_flag("--track", args->track, "Track the camera by ICP instead of using the simulated poses");
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      ScanOptions options;
      options.views = args->views;
      options.object_size = args->size;
      options.voxel_size = args->voxel;
      options.noise = !args->no_noise;
      options.track = args->track;
      options.seed = common.seed;
      const TriangleMesh source = read_triangle_mesh(args->mesh);
      const auto t0 = std::chrono::steady_clock::now();
      ScanResult scan;
      {
        ProgressBar bar("scan", 2 * options.views);
        scan = naming_input(args->mesh, [&] { return scan_mesh(source, options, [&] { bar.advance(); }); });
      }
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::string ext = std::filesystem::path(args->out).extension().string();
      nlohmann::json result{{"out", args->out},
                            {"views", options.views},
                            {"seconds", secs},
                            {"valid_pixel_fraction", scan.valid_fraction},
                            {"voxel_size_m", scan.voxel_size}};
      if (ext == ".pcd") {
        write_point_cloud(args->out, PointCloud(scan.mesh.vertices()));
        result["points"] = scan.mesh.num_vertices();
      } else {
        write_triangle_mesh(args->out, scan.mesh);
        result["vertices"] = scan.mesh.num_vertices();
        result["triangles"] = scan.mesh.num_triangles();
      }
      print_result(common, result);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

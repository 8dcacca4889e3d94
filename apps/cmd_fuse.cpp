// mrf3d fuse: TSDF fusion of a capture folder into a mesh and/or point cloud.
#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>

#include "cli_common.h"
#include "cli_parse.h"
#include "mrf3d/io/camera_trajectory_file.h"
#include "mrf3d/io/read_image.h"
#include "mrf3d/io/write_point_cloud.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/sensor/capture_folder.h"
#include "mrf3d/sensor/fuse_frames.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"

namespace mrf3d::cli {

namespace {

double rotation_angle_deg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() * 180.0 / M_PI; }

// With a turntable capture's true object poses: the error of the estimated relative motion of each frame.
nlohmann::json rotation_compensation_error(const CameraTrajectory& estimated, const CameraTrajectory& camera,
                                           const CameraTrajectory& object) {
  double sum = 0, worst = 0;
  const std::size_t n = std::min({estimated.size(), camera.size(), object.size()});
  const Eigen::Matrix4d true0 = object[0].inverse() * camera[0];
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Matrix4d truth = true0.inverse() * (object[i].inverse() * camera[i]);
    const Eigen::Matrix4d est = estimated[0].inverse() * estimated[i];
    const double err = rotation_angle_deg((truth.inverse() * est).topLeftCorner<3, 3>());
    sum += err;
    worst = std::max(worst, err);
  }
  return {{"mean_rotation_error_deg", n ? sum / n : 0}, {"max_rotation_error_deg", worst}};
}

}  // namespace

void register_fuse(Registration r) {
  struct Args {
    std::string dir, out, points, box, bounds, intrinsics, trajectory, poses_out;
    bool track = false, turntable = false;
    float voxel = 0, trunc_voxels = 4, max_depth = 4;
    double depth_scale = 1000;
    int frames = 0;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = r.root.add_subcommand("fuse", "Fuse a folder of depth frames into a TSDF volume; extract a mesh");
  sub->add_option("dir", args->dir, "Capture folder: depth/, [color/|image/], [intrinsics.json], [trajectory.log]")
      ->required();
  sub->add_option("--out", args->out, "Output mesh (marching cubes; .ply .obj .off .stl)");
  sub->add_option("--points", args->points, "Output point cloud of the zero crossings (.ply .pcd)");
  sub->add_flag("--track", args->track, "Track the camera by frame-to-model point-to-plane ICP instead of given poses");
  sub->add_flag("--turntable", args->turntable,
                "Fixed camera, rotating object: segment by --box and compensate the rotation by registration");
  sub->add_option("--box", args->box, "Camera-space segmentation box xmin,ymin,zmin,xmax,ymax,zmax [m]");
  sub->add_option("--bounds", args->bounds, "World-space volume bounds xmin,ymin,zmin,xmax,ymax,zmax [m]");
  sub->add_option("--voxel", args->voxel, "Voxel size [m] (default: longest side of the bounds / 256)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--trunc-voxels", args->trunc_voxels, "Truncation distance in voxels")->check(CLI::PositiveNumber);
  sub->add_option("--max-depth", args->max_depth, "Ignore depth beyond this [m]")->check(CLI::PositiveNumber);
  sub->add_option("--depth-scale", args->depth_scale, "Depth PNG units per metre")->check(CLI::PositiveNumber);
  sub->add_option("--intrinsics", args->intrinsics, "Camera intrinsics JSON (default: DIR/intrinsics.json)");
  sub->add_option("--trajectory", args->trajectory, "Camera trajectory .log / TUM .txt (default: DIR/trajectory.log)");
  sub->add_option("--frames", args->frames, "Use only the first N frames")->check(CLI::PositiveNumber);
  sub->add_option("--poses-out", args->poses_out, "Write the camera poses used (tracked or given) as .log");
  add_common_options(*sub, r.common);
  sub->callback([args, &run = r.run, &common = r.common] {
    run = [args, &common] {
      if (args->out.empty() && args->points.empty()) throw UsageError("fuse: give --out and/or --points");
      CaptureFolderOverrides overrides;
      if (!args->intrinsics.empty()) overrides.intrinsics = args->intrinsics;
      if (!args->trajectory.empty()) overrides.trajectory = args->trajectory;
      overrides.depth_scale = args->depth_scale;
      overrides.max_frames = args->frames;
      const CaptureFolder folder = open_capture_folder(args->dir, overrides);

      FuseOptions options;
      options.voxel_size = args->voxel;
      options.truncation_voxels = args->trunc_voxels;
      options.max_depth = args->max_depth;
      options.track = args->track || args->turntable;
      if (!args->box.empty()) options.box = parse_box(args->box, "--box");
      if (!args->bounds.empty()) {
        const CameraBox b = parse_box(args->bounds, "--bounds");
        options.bounds = Eigen::AlignedBox3f(b.min, b.max);
      }
      if (args->turntable && !options.box)
        spdlog::warn("fuse: --turntable without --box: every valid pixel is taken as the object");

      DepthFrameSource source;
      source.count = static_cast<int>(folder.depth_files.size());
      source.intrinsic = folder.intrinsic;
      source.depth = [&](int i) { return read_depth_image(folder.depth_files[i], folder.depth_scale); };
      if (!folder.color_files.empty()) source.color = [&](int i) { return read_color_image(folder.color_files[i]); };
      source.poses = folder.trajectory;
      if (options.track && source.poses) source.poses->resize(1);  // tracking starts from the first given pose
      if (!options.track && !source.poses)
        throw InputError(args->dir, "", "has no trajectory.log; give --trajectory or use --track");

      const auto t0 = std::chrono::steady_clock::now();
      FuseResult fused;
      {
        ProgressBar bar("fuse", source.count);
        fused = fuse_frames(source, options, [&] { bar.advance(); });
      }
      const double fuse_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

      nlohmann::json result{
          {"frames", source.count},
          {"fuse_seconds", fuse_s},
          {"volume_dims",
           {fused.volume->options().dims.x(), fused.volume->options().dims.y(), fused.volume->options().dims.z()}},
          {"voxel_size_m", fused.volume->options().voxel_size},
          {"tracked", options.track}};
      // Extract everything first, then write, so that a failure leaves no partial set of outputs.
      std::optional<TriangleMesh> mesh;
      std::optional<PointCloud> cloud;
      if (!args->out.empty()) {
        mesh = fused.volume->extract_triangle_mesh();
        if (mesh->empty()) throw Error("fuse: the fused volume holds no surface; nothing to write to " + args->out);
      }
      if (!args->points.empty()) {
        cloud = fused.volume->extract_point_cloud();
        if (cloud->empty()) throw Error("fuse: the fused volume holds no surface; nothing to write to " + args->points);
      }
      if (mesh) {
        write_triangle_mesh(args->out, *mesh);
        result["mesh"] = {
            {"path", args->out}, {"vertices", mesh->num_vertices()}, {"triangles", mesh->num_triangles()}};
      }
      if (cloud) {
        write_point_cloud(args->points, *cloud);
        result["point_cloud"] = {{"path", args->points}, {"points", cloud->size()}};
      }
      if (!fused.tracking.empty()) {
        double fitness = 0, rmse = 0;
        for (const auto& t : fused.tracking) fitness += t.fitness, rmse += t.rmse;
        result["icp_mean_fitness"] = fitness / fused.tracking.size();
        result["icp_mean_rmse_m"] = rmse / fused.tracking.size();
        const std::filesystem::path truth = std::filesystem::path(args->dir) / "object_poses.log";
        if (folder.trajectory && std::filesystem::exists(truth))
          result["rotation_compensation"] =
              rotation_compensation_error(fused.poses, *folder.trajectory, read_camera_trajectory(truth));
      }
      if (!args->poses_out.empty()) write_camera_trajectory(args->poses_out, fused.poses);
      print_result(common, result);
      return 0;
    };
  });
}

}  // namespace mrf3d::cli

#include "mrf3d/garment/hanging_capture.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>

#include "mrf3d/sensor/capture_folder.h"
#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace fs = std::filesystem;

namespace {

void require(bool ok, const std::string& field, const std::string& problem) {
  if (!ok) throw InputError("hanging capture", field, problem);
}

}  // namespace

HangingCaptureSetup plan_hanging_capture(const HangingCaptureOptions& o) {
  require(o.frames >= 1, "frames", "must be at least 1, got " + std::to_string(o.frames));
  require(o.volume_dims.minCoeff() >= 8, "volume_dims", "need at least 8 voxels per axis");
  require(std::isfinite(o.voxels_per_metre) && o.voxels_per_metre > 0, "voxels_per_metre", "must be positive");
  require(std::isfinite(o.grasp_height) && std::isfinite(o.camera_height) && std::isfinite(o.camera_distance) &&
              std::isfinite(o.camera_pitch_deg) && std::isfinite(o.volume_top_margin),
          "geometry", "values must be finite");
  require(o.camera_distance > 0, "camera_distance", "must be positive");
  require(std::abs(o.camera_pitch_deg) < 80, "camera_pitch_deg", "must be within ±80°");
  require(o.truncation_voxels > 0, "truncation_voxels", "must be positive");

  HangingCaptureSetup s;
  s.voxel_size = static_cast<float>(1.0 / o.voxels_per_metre);
  // Garment z (up) → world y, garment y → world −z, garment x → world x; the held point at (0, grasp_height, 0).
  s.garment_to_world.setZero();
  s.garment_to_world(0, 0) = 1;
  s.garment_to_world(1, 2) = 1;
  s.garment_to_world(2, 1) = -1;
  s.garment_to_world(3, 3) = 1;
  s.garment_to_world(1, 3) = o.grasp_height;

  const Eigen::Vector3f size = o.volume_dims.cast<float>() * s.voxel_size;
  const float top = static_cast<float>(o.grasp_height + o.volume_top_margin);
  s.volume_bounds = Eigen::AlignedBox3f(Eigen::Vector3f(-size.x() / 2, top - size.y(), -size.z() / 2),
                                        Eigen::Vector3f(size.x() / 2, top, size.z() / 2));

  const double pitch = o.camera_pitch_deg * std::numbers::pi / 180;
  const Eigen::Vector3d eye(0, o.camera_height, o.camera_distance);
  const Eigen::Vector3d target = eye + Eigen::Vector3d(0, std::sin(pitch), -std::cos(pitch));
  const Eigen::Matrix4d camera = look_at(eye, target, Eigen::Vector3d::UnitY());
  require(!s.volume_bounds.contains(eye.cast<float>()), "camera_distance",
          "the camera lies inside the TSDF volume; move it further away or shrink the volume");

  // The segmentation box: the volume's box seen from the camera (its corners' bounding box in camera space).
  const Eigen::Matrix4d world_to_camera = camera.inverse();
  Eigen::AlignedBox3f box;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3f corner = s.volume_bounds.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c));
    box.extend((world_to_camera * corner.cast<double>().homogeneous()).head<3>().cast<float>());
  }
  s.segmentation_box = CameraBox{box.min(), box.max()};
  s.segmentation_box.min.z() = std::max(s.segmentation_box.min.z(), 0.01f);

  s.sensor.mode = CaptureMode::turntable;
  s.sensor.frames = o.frames;
  s.sensor.object_size = 0;
  s.sensor.intrinsic = o.intrinsic;
  s.sensor.noise = o.noise;
  s.sensor.noise_options = o.noise_options;
  s.sensor.color = false;
  s.sensor.seed = o.seed;
  const Eigen::Vector3d pivot(0, o.grasp_height, 0);
  s.sensor.pivot = pivot;
  s.capture.mesh_to_world = s.garment_to_world;
  s.capture.scale = 1.0;
  s.capture.camera_poses.assign(static_cast<std::size_t>(o.frames), camera);
  s.capture.object_poses = turntable_object_poses(pivot, Eigen::Vector3d::UnitY(), o.frames);
  return s;
}

nlohmann::json hanging_capture_to_json(const HangingCaptureOptions& o) {
  const auto& k = o.intrinsic;
  return {{"frames", o.frames},
          {"grasp_height_m", o.grasp_height},
          {"camera_height_m", o.camera_height},
          {"camera_distance_m", o.camera_distance},
          {"camera_pitch_deg", o.camera_pitch_deg},
          {"volume_dims", {o.volume_dims.x(), o.volume_dims.y(), o.volume_dims.z()}},
          {"voxels_per_metre", o.voxels_per_metre},
          {"volume_top_margin_m", o.volume_top_margin},
          {"truncation_voxels", o.truncation_voxels},
          {"intrinsic", {k.width(), k.height(), k.fx(), k.fy(), k.cx(), k.cy()}},
          {"noise", o.noise},
          {"seed", o.seed}};
}

HangingCaptureOptions hanging_capture_from_json(const nlohmann::json& j, const std::string& source) {
  HangingCaptureOptions o;
  auto get = [&](const char* key, auto& out) {
    if (!j.contains(key)) throw InputError(source, key, "missing");
    try {
      j.at(key).get_to(out);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(source, key, e.what());
    }
  };
  get("frames", o.frames);
  get("grasp_height_m", o.grasp_height);
  get("camera_height_m", o.camera_height);
  get("camera_distance_m", o.camera_distance);
  get("camera_pitch_deg", o.camera_pitch_deg);
  std::vector<int> dims;
  get("volume_dims", dims);
  if (dims.size() != 3) throw InputError(source, "volume_dims", "needs 3 values");
  o.volume_dims = Eigen::Vector3i(dims[0], dims[1], dims[2]);
  get("voxels_per_metre", o.voxels_per_metre);
  get("volume_top_margin_m", o.volume_top_margin);
  get("truncation_voxels", o.truncation_voxels);
  std::vector<double> k;
  get("intrinsic", k);
  if (k.size() != 6) throw InputError(source, "intrinsic", "needs width, height, fx, fy, cx, cy");
  try {
    o.intrinsic = PinholeCameraIntrinsic(static_cast<int>(k[0]), static_cast<int>(k[1]), k[2], k[3], k[4], k[5]);
  } catch (const Error& e) {
    throw InputError(source, "intrinsic", e.what());
  }
  get("noise", o.noise);
  get("seed", o.seed);
  return o;
}

void write_hanging_capture(const fs::path& dir, const TriangleMesh& garment_mesh, const HangingCaptureOptions& options,
                           const HangingCaptureTruth& truth, const std::function<void()>& progress) {
  if (garment_mesh.empty()) throw Error("hanging capture: the garment mesh has no triangles");
  const HangingCaptureSetup setup = plan_hanging_capture(options);
  // The garment must fit the volume in every turntable position: its horizontal radius and its height.
  const Points3f& v = garment_mesh.vertices();
  const float radius = v.leftCols<2>().rowwise().norm().maxCoeff();
  const Eigen::Vector3f size = setup.volume_bounds.sizes();
  const float lowest = static_cast<float>(options.grasp_height) + v.col(2).minCoeff();
  const float highest = static_cast<float>(options.grasp_height) + v.col(2).maxCoeff();
  if (radius > 0.5f * std::min(size.x(), size.z()) || lowest < setup.volume_bounds.min().y() ||
      highest > setup.volume_bounds.max().y())
    throw Error("hanging capture: the garment (radius " + std::to_string(radius) + " m, " +
                std::to_string(highest - lowest) + " m high) does not fit the " + std::to_string(size.x()) + " × " +
                std::to_string(size.y()) + " × " + std::to_string(size.z()) + " m volume");

  nlohmann::json meta{{"format", "mrf3d-hanging-capture"}, {"version", 1}, {"rig", hanging_capture_to_json(options)}};
  nlohmann::json t;
  if (!truth.garment.empty()) t["garment"] = truth.garment;
  if (truth.grasp_index >= 0) t["grasp_index"] = truth.grasp_index;
  if (truth.grasp_vertex >= 0) t["grasp_vertex"] = truth.grasp_vertex;
  if (!truth.material.empty()) t["material"] = truth.material;
  if (truth.entry >= 0) t["entry"] = truth.entry;
  if (!t.empty()) meta["truth"] = t;

  // write_simulated_capture writes its folder atomically; hanging.json is added to a staging folder, which then
  // replaces `dir`, so a reader never sees the capture without its rig.
  const fs::path staging = dir.parent_path() / (dir.filename().string() + ".staging");
  fs::remove_all(staging);
  try {
    write_simulated_capture(staging, garment_mesh, setup.sensor, setup.capture, "hanging garment", progress);
    std::ofstream(staging / "hanging.json") << meta.dump(2) << "\n";
    if (!fs::exists(staging / "hanging.json")) throw Error("cannot write " + (staging / "hanging.json").string());
    fs::remove_all(dir);
    fs::rename(staging, dir);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staging, ec);
    throw;
  }
}

bool read_hanging_capture_json(const fs::path& dir, HangingCaptureOptions& options, HangingCaptureTruth& truth) {
  const fs::path path = dir / "hanging.json";
  if (!fs::exists(path)) return false;
  nlohmann::json j;
  try {
    std::ifstream in(path);
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path.string(), "", std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("format", "") != "mrf3d-hanging-capture" || j.value("version", 0) != 1)
    throw InputError(path.string(), "format", "not an mrf3d-hanging-capture version 1 file");
  if (!j.contains("rig")) throw InputError(path.string(), "rig", "missing");
  HangingCaptureOptions o = hanging_capture_from_json(j["rig"], path.string());
  HangingCaptureTruth t;
  if (j.contains("truth")) {
    const auto& jt = j["truth"];
    try {
      t.garment = jt.value("garment", "");
      t.grasp_index = jt.value("grasp_index", -1);
      t.grasp_vertex = jt.value("grasp_vertex", -1);
      t.material = jt.value("material", "");
      t.entry = jt.value("entry", -1);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(path.string(), "truth", e.what());
    }
  }
  options = o;
  truth = t;
  return true;
}

}  // namespace mrf3d

#pragma once
// The capture rig of seed §4.5.1 / §4.5.3 for a garment held by one point: a fixed depth camera on a horizontal
// platform 1.2 m above the floor watches the garment while the robot turns it through one full turn about the
// vertical line through the grasp point (~300 frames, 10 s at 30 fps). The TSDF volume of the reconstruction is
// fixed in the world: seed X = 384, Y = Z = 768 voxels at 384 voxels per metre (1 m across the view, 2 m high,
// 2 m deep), here with y vertical.
//
// Frames: the garment frame is that of a database entry (metres, held point at the origin, gravity −z). The world
// frame is the sensor substrate's (+y up, floor at y = 0, rotation axis the vertical line x = z = 0); the camera
// sits at (0, camera_height, camera_distance) and looks horizontally (tilted by camera_pitch_deg) towards the axis.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>

#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/depth_to_points.h"
#include "mrf3d/sensor/kinect_noise_model.h"
#include "mrf3d/sensor/simulate_capture.h"

namespace mrf3d {

struct HangingCaptureOptions {
  int frames = 300;                            // frames over one full turn (seed: ~300)
  double grasp_height = 1.6;                   // height of the held point above the floor [m]
  double camera_height = 1.2;                  // sensor height above the floor [m] (seed: 1.2 m)
  double camera_distance = 1.5;                // horizontal distance of the sensor from the rotation axis [m]
  double camera_pitch_deg = 0;                 // camera tilt above the horizontal (seed: horizontal platform)
  Eigen::Vector3i volume_dims{384, 768, 768};  // TSDF voxels along world x, y (up), z (seed §4.5.3)
  double voxels_per_metre = 384;               // TSDF resolution (seed §4.5.3)
  double volume_top_margin = 0.1;              // the volume's top lies this far above the held point [m]
  float truncation_voxels = 4;                 // TSDF truncation distance in voxels
  PinholeCameraIntrinsic intrinsic;            // the sensor (Kinect v1 default)
  bool noise = true;                           // apply the Kinect noise model
  KinectNoiseOptions noise_options;            // its parameters
  bool known_rotation = false;                 // fuse with the turntable's true rotation instead of ICP compensation
  std::uint64_t seed = 0;                      // seeds the sensor noise
};

// Everything derived from the options: where the garment, the camera and the volume are.
struct HangingCaptureSetup {
  CaptureSetup capture;               // mesh_to_world = garment_to_world, fixed camera, turntable object poses
  Eigen::Matrix4d garment_to_world;   // rigid: garment frame (z up, held point at 0) into the world (y up)
  Eigen::AlignedBox3f volume_bounds;  // world-frame box of the TSDF volume [m]
  float voxel_size;                   // [m]
  CameraBox segmentation_box;         // the camera-space box that segments the garment (the volume's box)
  CaptureOptions sensor;              // the substrate's capture options (turntable, intrinsic, noise, seed)
};

// Inputs: options. Output: the rig. Throws mrf3d::InputError("hanging capture", field, problem) on a non-positive
// frame count, dims or resolution, a camera inside the volume, or non-finite values.
HangingCaptureSetup plan_hanging_capture(const HangingCaptureOptions& options);

// The rig as JSON (stored as hanging.json in a capture folder) and back. from_json throws
// mrf3d::InputError(source, key, problem) on a missing or malformed field.
nlohmann::json hanging_capture_to_json(const HangingCaptureOptions& options);
HangingCaptureOptions hanging_capture_from_json(const nlohmann::json& j, const std::string& source);

// What is known about a simulated capture's garment (stored in hanging.json; optional).
struct HangingCaptureTruth {
  std::string garment;    // garment name, or empty
  int grasp_index = -1;   // grasp point index in the database, or -1
  int grasp_vertex = -1;  // held vertex of the rest mesh, or -1
  std::string material;   // material name, or empty
  int entry = -1;         // database entry simulated, or -1
};

// Renders the turntable capture of `garment_mesh` (garment frame) and writes it as a capture folder at `dir`
// (depth/, intrinsics.json, trajectory.log = the fixed camera, object_poses.log, capture.json, hanging.json with
// the rig and `truth`), atomically: the folder appears complete or not at all. `progress` is called per frame.
// Throws mrf3d::Error if the mesh is empty or lies partly outside the volume.
void write_hanging_capture(const std::filesystem::path& dir, const TriangleMesh& garment_mesh,
                           const HangingCaptureOptions& options, const HangingCaptureTruth& truth = {},
                           const std::function<void()>& progress = {});

// Reads hanging.json of a capture folder: the rig, and the truth when it is recorded. Returns false (and leaves
// the outputs alone) when the folder has no hanging.json. Throws mrf3d::InputError on a malformed file.
bool read_hanging_capture_json(const std::filesystem::path& dir, HangingCaptureOptions& options,
                               HangingCaptureTruth& truth);

}  // namespace mrf3d

#pragma once
// Simulated depth-sensor capture of a mesh (issue 2, `mrf3d capture`): the mesh is placed in a world frame at a
// physical size, a trajectory is generated (hand-held orbit, fixed camera + turntable, or K random views), each frame
// is ray cast, noise is applied (Kinect v1 model) and a shaded colour frame is rendered.
//
// World frame: the mesh's bounding-box centre at the origin, mesh +y up, scaled so that its longest side is
// `object_size` metres. mesh_to_world maps the mesh's own coordinates into it.
#include <Eigen/Core>
#include <cstdint>
#include <functional>

#include "mrf3d/geometry/camera_trajectory.h"
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/geometry/triangle_mesh.h"
#include "mrf3d/sensor/kinect_noise_model.h"

namespace mrf3d {

enum class CaptureMode {
  orbit,      // hand-held camera circling the object
  turntable,  // fixed camera, object rotating about a vertical axis through `pivot` (the garment setup)
  views,      // K random partial viewpoints
};

struct CaptureOptions {
  CaptureMode mode = CaptureMode::orbit;  // trajectory kind
  int frames = 60;                        // frames (orbit, turntable) or views (views)
  double object_size = 0.3;               // longest side of the object [m]; 0 keeps the mesh's units as metres
  double distance = 0;                    // camera distance from the object centre [m]; 0 = auto from size and FoV
  double elevation_deg = 20;              // orbit / turntable camera elevation above the horizontal
  double min_elevation_deg = -10;         // views: elevation range
  double max_elevation_deg = 60;
  double jitter_m = 0.005;           // orbit: hand jitter
  Eigen::Vector3d pivot{0, 0, 0};    // turntable: a point on the rotation axis, world frame [m]
  PinholeCameraIntrinsic intrinsic;  // the sensor
  bool noise = true;                 // apply the Kinect noise model
  KinectNoiseOptions noise_options;  // its parameters
  bool color = true;                 // render shaded colour frames
  std::uint64_t seed = 0;            // seeds trajectory jitter and noise
};

struct CaptureSetup {
  Eigen::Matrix4d mesh_to_world;  // similarity placing the mesh in the world frame
  double scale;                   // metres per mesh unit
  CameraTrajectory camera_poses;  // camera-to-world per frame
  CameraTrajectory object_poses;  // object-to-world per frame (identity except for turntable)
};

// The placement and trajectory for `mesh` under `options` (no rendering). Throws mrf3d::Error on an empty mesh
// or nonsensical options.
CaptureSetup plan_capture(const TriangleMesh& mesh, const CaptureOptions& options);

// One captured frame, handed to the sink in frame order.
struct CapturedFrame {
  int index;                // frame number
  const DepthImage& depth;  // noisy (or clean) depth [m]
  const ColorImage* color;  // shaded colour, or null when options.color is false
};

// Renders every frame of `setup` and passes it to `sink`; frames are rendered in parallel batches but delivered in
// order, so output is identical for any thread count.
void simulate_capture(const TriangleMesh& mesh, const CaptureOptions& options, const CaptureSetup& setup,
                      const std::function<void(const CapturedFrame&)>& sink);

}  // namespace mrf3d

#pragma once
// Fusion of a depth sequence into a TSDF volume (issue 2, `mrf3d fuse`): with the given camera poses, or with poses
// tracked by frame-to-model point-to-plane ICP against the volume's own ray-cast surface (KinectFusion). For a fixed
// camera watching a rotating object (seed §4.3.1) each frame is first segmented by a 3D box in camera space; tracking
// the camera relative to the object then compensates the object's rotation.
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "mrf3d/geometry/camera_trajectory.h"
#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"
#include "mrf3d/sensor/depth_to_points.h"
#include "mrf3d/sensor/icp.h"
#include "mrf3d/sensor/tsdf_volume.h"

namespace mrf3d {

// Where the frames come from; loaders are called once per frame, in order (so a sequence can stream from disk).
struct DepthFrameSource {
  int count = 0;                          // number of frames
  PinholeCameraIntrinsic intrinsic;       // of every frame
  std::function<DepthImage(int)> depth;   // frame i's depth [m]
  std::function<ColorImage(int)> color;   // frame i's colour, or empty
  std::optional<CameraTrajectory> poses;  // camera-to-world per frame, if known
};

// ICP settings for frame-to-model tracking: correspondences within 2 cm, and no early stop on a stalled RMSE
// (on a rotating object the point-to-plane RMSE can be lowest at a pose that slips behind the true one).
inline IcpOptions tracking_icp_options() {
  IcpOptions o;
  o.max_iterations = 20;
  o.max_distance = 0.02;
  o.relative_rmse_tolerance = 0;
  return o;
}

struct FuseOptions {
  float voxel_size = 0;                       // [m]; 0 = longest side of the bounds / 256
  int max_dims = 512;                         // cap on voxels per axis when the voxel size is automatic
  float truncation_voxels = 4;                // truncation distance in voxels
  float max_depth = 4.0f;                     // ignore depth beyond this [m]
  std::optional<Eigen::AlignedBox3f> bounds;  // world-frame volume; automatic from the frames otherwise
  bool track = false;                       // estimate poses by frame-to-model ICP (ignores given poses but the first)
  std::optional<CameraBox> box;             // keep only depth inside this camera-space box
  IcpOptions icp = tracking_icp_options();  // tracking ICP settings
  int icp_stride = 2;                       // use every n-th pixel of a frame as ICP source
  float min_model_cos = 0.26f;              // tracking ignores model points seen at more than ~75° incidence
};

struct FuseResult {
  std::unique_ptr<TsdfVolume> volume;  // the fused volume
  CameraTrajectory poses;              // the camera-to-world pose used for every frame
  std::vector<IcpResult> tracking;     // per frame (from frame 1) when tracking, else empty
};

// Throws mrf3d::Error if there is no frame, if poses are needed and missing or short, or if no frame has a valid
// pixel (inside the box). `progress` (optional) is called after each frame.
FuseResult fuse_frames(const DepthFrameSource& source, const FuseOptions& options,
                       const std::function<void()>& progress = {});

}  // namespace mrf3d

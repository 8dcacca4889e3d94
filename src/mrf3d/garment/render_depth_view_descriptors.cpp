#include "mrf3d/garment/render_depth_view_descriptors.h"

#include <span>
#include <string>

#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

std::vector<float> render_depth_view_descriptors(const TriangleMesh& hanging_mesh, const HangingCaptureOptions& rig,
                                                 int views, const DepthViewDescriptorOptions& options) {
  if (hanging_mesh.empty()) throw Error("depth views: the hanging mesh has no triangles");
  if (views < 1) throw Error("depth views: need at least 1 view, got " + std::to_string(views));
  const int dim = depth_view_descriptor_size(options);
  const HangingCaptureSetup setup = plan_hanging_capture(rig);
  const RaycastingScene scene(transform_mesh(hanging_mesh, setup.garment_to_world));
  const CameraTrajectory poses = turntable_object_poses(setup.sensor.pivot, Eigen::Vector3d::UnitY(), views);
  const Eigen::Matrix4d& camera = setup.capture.camera_poses.front();
  std::vector<float> out(static_cast<std::size_t>(views) * static_cast<std::size_t>(dim));
  for (int v = 0; v < views; ++v) {
    const DepthRender render = scene.render(rig.intrinsic, camera, poses[static_cast<std::size_t>(v)]);
    compute_depth_view_descriptor(render.depth, rig.intrinsic, setup.segmentation_box, options,
                                  std::span(out).subspan(static_cast<std::size_t>(v) * dim, dim));
  }
  return out;
}

}  // namespace mrf3d

// Fusion pipeline: given poses, and the fixed-camera rotating-object case with rotation compensation (seed §4.3.1).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdlib>

#include "mrf3d/geometry/compare_surfaces.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/geometry/transform_mesh.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/sensor/fuse_frames.h"
#include "mrf3d/sensor/simulate_capture.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

using namespace mrf3d;

namespace {

struct Sequence {
  CaptureSetup setup;
  std::vector<DepthImage> frames;
  TriangleMesh world_mesh;
};

Sequence capture(const TriangleMesh& mesh, CaptureMode mode, int frames, bool noise) {
  CaptureOptions o;
  o.mode = mode;
  o.frames = frames;
  o.object_size = 0.25;
  o.noise = noise;
  o.color = false;
  o.seed = 11;
  Sequence s;
  s.setup = plan_capture(mesh, o);
  simulate_capture(mesh, o, s.setup, [&](const CapturedFrame& f) { s.frames.push_back(f.depth); });
  s.world_mesh = transform_mesh(mesh, s.setup.mesh_to_world);
  return s;
}

DepthFrameSource source_of(const Sequence& s) {
  DepthFrameSource src;
  src.count = static_cast<int>(s.frames.size());
  src.depth = [&s](int i) { return s.frames[i]; };
  src.poses = s.setup.camera_poses;
  return src;
}

double chamfer_to(const TriangleMesh& fused, const TriangleMesh& truth) {
  Rng rng(1);
  return compare_surfaces(sample_surface(truth, 20000, rng), sample_surface(fused, 20000, rng), 0.005).mean_b_to_a;
}

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

}  // namespace

TEST(FuseFrames, GivenPosesReproduceTheSurface) {
  const TriangleMesh mesh = read_triangle_mesh(test::repo_root() / "data/embedded/meshes/milk.ply");
  const Sequence s = capture(mesh, CaptureMode::orbit, sanitized() ? 8 : 24, false);
  FuseOptions o;
  o.voxel_size = 0.002f;
  const FuseResult r = fuse_frames(source_of(s), o);
  const TriangleMesh fused = r.volume->extract_triangle_mesh();
  ASSERT_FALSE(fused.empty());
  // Every fused vertex lies on the true surface within one voxel on average.
  EXPECT_LT(chamfer_to(fused, s.world_mesh), 0.002);
}

TEST(FuseFrames, TurntableRotationIsCompensatedByRegistration) {
  const TriangleMesh mesh = read_triangle_mesh(test::repo_root() / "data/embedded/meshes/milk.ply");
  const int frames = sanitized() ? 30 : 90;
  const Sequence s = capture(mesh, CaptureMode::turntable, frames, true);
  DepthFrameSource src = source_of(s);
  src.poses->resize(1);  // only the fixed camera's pose is known
  FuseOptions o;
  o.voxel_size = 0.002f;
  o.track = true;
  // The box segments the object from nothing here, but exercises the path; it is generous around the object.
  o.box = CameraBox{Eigen::Vector3f(-0.4f, -0.4f, 0.2f), Eigen::Vector3f(0.4f, 0.4f, 2.0f)};
  const FuseResult r = fuse_frames(src, o);
  ASSERT_EQ(r.poses.size(), static_cast<std::size_t>(frames));
  // The estimated camera motion relative to the object equals the true one: object pose O_i, camera C.
  double worst = 0;
  const Eigen::Matrix4d c = s.setup.camera_poses[0];
  for (int i = 0; i < frames; ++i) {
    const Eigen::Matrix4d truth = c.inverse() * s.setup.object_poses[i].inverse() * c;
    const Eigen::Matrix4d est = r.poses[0].inverse() * r.poses[i];
    worst = std::max(worst, Eigen::AngleAxisd(Eigen::Matrix3d((truth.inverse() * est).topLeftCorner<3, 3>())).angle());
  }
  EXPECT_LT(worst * 180 / M_PI, 3.0) << "rotation drift over a full turn";
  const TriangleMesh fused = r.volume->extract_triangle_mesh();
  ASSERT_FALSE(fused.empty());
}

TEST(FuseFrames, RejectsMissingPosesAndEmptyFrames) {
  DepthFrameSource src;
  src.count = 2;
  src.depth = [](int) { return DepthImage(640, 480, 1, 0.0f); };
  FuseOptions o;
  EXPECT_THROW(fuse_frames(src, o), Error);  // no poses, no tracking
  src.poses = CameraTrajectory(2, Eigen::Matrix4d::Identity());
  EXPECT_THROW(fuse_frames(src, o), Error);  // no valid pixel
}

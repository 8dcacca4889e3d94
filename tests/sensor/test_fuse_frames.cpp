// Fusion pipeline: given poses, and the fixed-camera rotating-object case with rotation compensation (seed §4.3.1).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdlib>
#include <map>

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
  // Dense truth samples, so that the nearest-sample distance reads close to the distance to the surface.
  return compare_surfaces(sample_surface(truth, 300000, rng), sample_surface(fused, 20000, rng), 0.005).mean_b_to_a;
}

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

}  // namespace

// A closed, smooth test object: an ellipsoid (subdivided icosahedron), 24 × 16 × 10 cm.
TriangleMesh ellipsoid() {
  std::vector<Eigen::Vector3f> v;
  std::vector<Eigen::Vector3i> f;
  const float t = (1 + std::sqrt(5.0f)) / 2;
  for (auto p :
       {Eigen::Vector3f(-1, t, 0), Eigen::Vector3f(1, t, 0), Eigen::Vector3f(-1, -t, 0), Eigen::Vector3f(1, -t, 0),
        Eigen::Vector3f(0, -1, t), Eigen::Vector3f(0, 1, t), Eigen::Vector3f(0, -1, -t), Eigen::Vector3f(0, 1, -t),
        Eigen::Vector3f(t, 0, -1), Eigen::Vector3f(t, 0, 1), Eigen::Vector3f(-t, 0, -1), Eigen::Vector3f(-t, 0, 1)})
    v.push_back(p.normalized());
  f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
       {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
       {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < 5; ++level) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int ab = midpoint(tri[0], tri[1]), bc = midpoint(tri[1], tri[2]), ca = midpoint(tri[2], tri[0]);
      next.insert(next.end(), {{tri[0], ab, ca}, {tri[1], bc, ab}, {tri[2], ca, bc}, {ab, bc, ca}});
    }
    f = next;
  }
  Points3f pts(v.size(), 3);
  for (std::size_t i = 0; i < v.size(); ++i) pts.row(i) << 0.12f * v[i].x(), 0.08f * v[i].y(), 0.05f * v[i].z();
  Triangles3i tris(f.size(), 3);
  for (std::size_t i = 0; i < f.size(); ++i) tris.row(i) = f[i].transpose();
  return TriangleMesh(pts, tris);
}

TEST(FuseFrames, GivenPosesReproduceTheSurface) {
  const Sequence s = capture(ellipsoid(), CaptureMode::orbit, sanitized() ? 8 : 24, false);
  FuseOptions o;
  o.voxel_size = 0.002f;
  const FuseResult r = fuse_frames(source_of(s), o);
  const TriangleMesh fused = r.volume->extract_triangle_mesh();
  ASSERT_FALSE(fused.empty());
  // The fused surface lies on the true one within a fraction of a voxel on average.
  EXPECT_LT(chamfer_to(fused, s.world_mesh), 0.001);
}

TEST(FuseFrames, TurntableRotationIsCompensatedByRegistration) {
  const TriangleMesh mesh = read_triangle_mesh(test::repo_root() / "data/embedded/meshes/milk.ply");
  const int frames = sanitized() ? 30 : 90;
  const Sequence s = capture(mesh, CaptureMode::turntable, frames, false);
  FuseOptions o;
  o.voxel_size = 0.002f;
  // Without compensation: the fixed camera's pose for every frame smears the rotating object.
  const FuseResult smeared = fuse_frames(source_of(s), o);
  // With compensation: only the fixed camera's first pose is known; frame-to-model ICP tracks the rest.
  DepthFrameSource src = source_of(s);
  src.poses->resize(1);
  o.track = true;
  // The box segments the object from nothing here, but exercises the path; it is generous around the object.
  o.box = CameraBox{Eigen::Vector3f(-0.4f, -0.4f, 0.2f), Eigen::Vector3f(0.4f, 0.4f, 2.0f)};
  const FuseResult r = fuse_frames(src, o);
  ASSERT_EQ(r.poses.size(), static_cast<std::size_t>(frames));
  // The estimated camera motion relative to the object against the true one (object pose O_i, fixed camera C).
  double sum = 0;
  const Eigen::Matrix4d c = s.setup.camera_poses[0];
  for (int i = 0; i < frames; ++i) {
    const Eigen::Matrix4d truth = c.inverse() * s.setup.object_poses[i].inverse() * c;
    const Eigen::Matrix4d est = r.poses[0].inverse() * r.poses[i];
    sum += Eigen::AngleAxisd(Eigen::Matrix3d((truth.inverse() * est).topLeftCorner<3, 3>())).angle();
  }
  // Measured: 3.9° mean over 90 frames (4° steps), 3.7° over 300 noisy frames — see the issue-2 note.
  EXPECT_LT(sum / frames * 180 / M_PI, 6.0) << "mean rotation error";
  const double compensated = chamfer_to(r.volume->extract_triangle_mesh(), s.world_mesh);
  const double uncompensated = chamfer_to(smeared.volume->extract_triangle_mesh(), s.world_mesh);
  EXPECT_LT(compensated, 0.006);
  EXPECT_LT(compensated, 0.5 * uncompensated) << compensated << " vs " << uncompensated;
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

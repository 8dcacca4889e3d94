#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>

#include "mrf3d/sensor/tsdf_volume.h"
#include "mrf3d/util/error.h"
#include "sphere_scene.h"

namespace mrf3d {
namespace {

using test::orbit_pose;
using test::render_sphere;

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

const Eigen::Vector3d kCentre(0.01, -0.02, 0.015);  // off the voxel grid on purpose
constexpr double kRadius = 0.15;

TsdfVolumeOptions sphere_volume_options() {
  TsdfVolumeOptions o;
  o.dims = {112, 112, 112};  // 0.448 m cube, 4 mm voxels
  o.voxel_size = 0.004f;
  o.origin = Eigen::Vector3f::Constant(-0.224f);
  o.truncation = 0.016f;
  return o;
}

// The sphere fused from `views` orbit views.
TsdfVolume fuse_sphere(int views, const PinholeCameraIntrinsic& k) {
  TsdfVolume volume(sphere_volume_options());
  for (int v = 0; v < views; ++v) {
    const Eigen::Matrix4d pose = orbit_pose(v, views, 0.6, kCentre);
    volume.integrate(render_sphere(k, pose, kCentre, kRadius), k, pose);
  }
  return volume;
}

PinholeCameraIntrinsic test_intrinsic() {
  // Half VGA under the sanitizers keeps the suite fast; same field of view.
  if (sanitized()) return PinholeCameraIntrinsic(320, 240, 262.5, 262.5, 159.5, 119.5);
  return PinholeCameraIntrinsic();
}

TEST(TsdfVolume, FusedSphereMeshLiesOnTheSphere) {
  const PinholeCameraIntrinsic k = test_intrinsic();
  const TsdfVolume volume = fuse_sphere(12, k);
  const TriangleMesh mesh = volume.extract_triangle_mesh();
  ASSERT_GT(mesh.num_vertices(), 5000);
  ASSERT_TRUE(mesh.has_vertex_normals());
  const float voxel = volume.options().voxel_size;
  double sum = 0, worst = 0;
  int outward = 0;
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d p = mesh.vertices().row(v).cast<double>().transpose() - kCentre;
    const double err = std::abs(p.norm() - kRadius);
    sum += err;
    worst = std::max(worst, err);
    if (mesh.vertex_normals().row(v).cast<double>().dot(p.normalized()) > 0.9) ++outward;
  }
  const double mean = sum / mesh.num_vertices();
  EXPECT_LE(worst, voxel) << "mean " << mean;
  EXPECT_LE(mean, 0.2 * voxel);
  EXPECT_GE(outward, 0.99 * mesh.num_vertices());
  // Triangles counter-clockwise seen from outside.
  int ccw = 0;
  for (Eigen::Index t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::Vector3f a = mesh.vertices().row(mesh.triangles()(t, 0));
    const Eigen::Vector3f b = mesh.vertices().row(mesh.triangles()(t, 1));
    const Eigen::Vector3f c = mesh.vertices().row(mesh.triangles()(t, 2));
    if ((b - a).cross(c - a).dot(a - kCentre.cast<float>()) > 0) ++ccw;
  }
  EXPECT_EQ(ccw, mesh.num_triangles());

  const PointCloud cloud = volume.extract_point_cloud();
  ASSERT_GE(cloud.size(), mesh.num_vertices());
  ASSERT_TRUE(cloud.has_normals());
  for (Eigen::Index v = 0; v < cloud.size(); v += 7) {
    const Eigen::Vector3d p = cloud.points().row(v).cast<double>().transpose() - kCentre;
    EXPECT_LE(std::abs(p.norm() - kRadius), voxel);
  }
}

TEST(TsdfVolume, RaycastMatchesAnalyticDepth) {
  const PinholeCameraIntrinsic k = test_intrinsic();
  const TsdfVolume volume = fuse_sphere(12, k);
  // A view not among the fused ones.
  const Eigen::Matrix4d pose = test::look_at(kCentre + Eigen::Vector3d(0.25, -0.4, 0.3), kCentre);
  const DepthImage truth = render_sphere(k, pose, kCentre, kRadius);
  const VertexNormalMap map = volume.raycast(k, pose);
  ASSERT_EQ(map.vertices.width(), k.width());
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  const Eigen::Vector3d eye = pose.topRightCorner<3, 1>();
  int expected = 0, hit = 0, spurious = 0;
  int good_normals = 0;
  double worst_depth = 0, worst_radial = 0;
  for (int v = 0; v < k.height(); ++v)
    for (int u = 0; u < k.width(); ++u) {
      const bool has = !std::isnan(map.vertices.at(u, v, 0));
      if (truth.at(u, v) == 0) {
        spurious += has;
        continue;
      }
      ++expected;
      if (!has) continue;
      ++hit;
      const Eigen::Vector3d p(map.vertices.at(u, v, 0), map.vertices.at(u, v, 1), map.vertices.at(u, v, 2));
      const Eigen::Vector3d n(map.normals.at(u, v, 0), map.normals.at(u, v, 1), map.normals.at(u, v, 2));
      const double z = (r.transpose() * (p - eye)).z();
      // Depth error grows as 1/cos(incidence) along grazing rays; the distance to the surface does not.
      const Eigen::Vector3d ray = r * Eigen::Vector3d((u - k.cx()) / k.fx(), (v - k.cy()) / k.fy(), 1.0);
      const Eigen::Vector3d surface = eye + truth.at(u, v) * ray;
      const double incidence = std::abs((surface - kCentre).normalized().dot(ray.normalized()));
      if (incidence > 0.5) worst_depth = std::max(worst_depth, std::abs(z - truth.at(u, v)));
      worst_radial = std::max(worst_radial, std::abs((p - kCentre).norm() - kRadius));
      EXPECT_NEAR(n.norm(), 1.0, 1e-3);
      const double outward = n.dot((p - kCentre).normalized());
      EXPECT_GT(outward, 0.7) << "pixel " << u << "," << v;
      good_normals += outward > 0.9;
      EXPECT_LT(n.dot(ray.normalized()), 0.2) << "normal faces away from the camera at pixel " << u << "," << v;
    }
  EXPECT_LE(worst_depth, volume.options().voxel_size);
  EXPECT_LE(worst_radial, volume.options().voxel_size);
  EXPECT_GE(hit, 0.98 * expected);
  EXPECT_GE(good_normals, 0.995 * hit);
  EXPECT_LE(spurious, 0.01 * expected);
}

TEST(TsdfVolume, SameFrameTwiceKeepsTsdfAndDoublesWeight) {
  const PinholeCameraIntrinsic k(160, 120, 131.25, 131.25, 79.5, 59.5);
  TsdfVolumeOptions o = sphere_volume_options();
  o.dims = {56, 56, 56};
  o.voxel_size = 0.008f;
  o.truncation = 0.032f;
  o.max_weight = 3;
  TsdfVolume volume(o);
  const Eigen::Matrix4d pose = orbit_pose(1, 8, 0.6, kCentre);
  const DepthImage depth = render_sphere(k, pose, kCentre, kRadius);
  volume.integrate(depth, k, pose);
  std::vector<float> tsdf1, weight1;
  for (int z = 0; z < o.dims.z(); ++z)
    for (int y = 0; y < o.dims.y(); ++y)
      for (int x = 0; x < o.dims.x(); ++x) {
        tsdf1.push_back(volume.tsdf(x, y, z));
        weight1.push_back(volume.weight(x, y, z));
      }
  int observed = 0;
  for (float w : weight1) {
    ASSERT_TRUE(w == 0 || w == 1);
    observed += w > 0;
  }
  ASSERT_GT(observed, 1000);
  volume.integrate(depth, k, pose);
  std::size_t n = 0;
  for (int z = 0; z < o.dims.z(); ++z)
    for (int y = 0; y < o.dims.y(); ++y)
      for (int x = 0; x < o.dims.x(); ++x, ++n) {
        ASSERT_EQ(volume.weight(x, y, z), 2 * weight1[n]);
        if (weight1[n] > 0) {
          ASSERT_EQ(volume.tsdf(x, y, z), tsdf1[n]);
          ASSERT_GE(tsdf1[n], -1.0f);
          ASSERT_LE(tsdf1[n], 1.0f);
        }
      }
  for (int rep = 0; rep < 3; ++rep) volume.integrate(depth, k, pose);
  n = 0;
  for (int z = 0; z < o.dims.z(); ++z)
    for (int y = 0; y < o.dims.y(); ++y)
      for (int x = 0; x < o.dims.x(); ++x, ++n) ASSERT_EQ(volume.weight(x, y, z), weight1[n] > 0 ? 3.0f : 0.0f);
  volume.reset();
  EXPECT_EQ(volume.weight(28, 28, 28), 0.0f);
  EXPECT_TRUE(volume.extract_triangle_mesh().empty());
}

// The brick culling must not lose any voxel the plain (all-voxel) projective update would write with sdf ≤ μ.
TEST(TsdfVolume, BrickCullingMatchesBruteForceNearTheSurface) {
  const PinholeCameraIntrinsic k(160, 120, 131.25, 131.25, 79.5, 59.5);
  TsdfVolumeOptions o = sphere_volume_options();
  o.dims = {60, 52, 57};  // not multiples of the brick size
  o.voxel_size = 0.008f;
  o.truncation = 0.024f;
  TsdfVolume volume(o);
  const Eigen::Matrix4d pose = orbit_pose(2, 8, 0.45, kCentre);  // close: the sphere overfills the view
  const DepthImage depth = render_sphere(k, pose, kCentre, kRadius);
  volume.integrate(depth, k, pose);
  const Eigen::Matrix4d w2c = pose.inverse();
  int band = 0;
  for (int z = 0; z < o.dims.z(); ++z)
    for (int y = 0; y < o.dims.y(); ++y)
      for (int x = 0; x < o.dims.x(); ++x) {
        const Eigen::Vector3d c = o.origin.cast<double>() +
                                  (Eigen::Vector3d(x, y, z).array() + 0.5).matrix() * static_cast<double>(o.voxel_size);
        const Eigen::Vector3d p = w2c.topLeftCorner<3, 3>() * c + w2c.topRightCorner<3, 1>();
        if (p.z() <= 0) continue;
        const double u = k.fx() * p.x() / p.z() + k.cx() + 0.5, v = k.fy() * p.y() / p.z() + k.cy() + 0.5;
        if (u < 0 || v < 0 || u >= k.width() || v >= k.height()) continue;
        // Stay clear of pixel borders and the band's edges, where float rounding may legitimately differ.
        if (std::abs(u - std::round(u)) < 1e-3 || std::abs(v - std::round(v)) < 1e-3) continue;
        const float d = depth.at(static_cast<int>(u), static_cast<int>(v));
        if (d <= 0) continue;
        const double sdf = d - p.z();
        if (sdf < -o.truncation + 1e-5 || sdf > o.truncation - 1e-5) continue;
        ++band;
        ASSERT_EQ(volume.weight(x, y, z), 1.0f) << x << "," << y << "," << z;
        ASSERT_NEAR(volume.tsdf(x, y, z), sdf / o.truncation, 1e-3);
      }
  EXPECT_GT(band, 2000);
}

TEST(TsdfVolume, ColoursAreAveraged) {
  const PinholeCameraIntrinsic k(160, 120, 131.25, 131.25, 79.5, 59.5);
  TsdfVolumeOptions o = sphere_volume_options();
  o.dims = {56, 56, 56};
  o.voxel_size = 0.008f;
  o.truncation = 0.032f;
  TsdfVolume volume(o);
  const Eigen::Matrix4d pose = orbit_pose(0, 8, 0.6, kCentre);
  const DepthImage depth = render_sphere(k, pose, kCentre, kRadius);
  ColorImage red(k.width(), k.height(), 3, 0), blue(k.width(), k.height(), 3, 0);
  for (int v = 0; v < k.height(); ++v)
    for (int u = 0; u < k.width(); ++u) {
      red.at(u, v, 0) = 200;
      blue.at(u, v, 2) = 100;
    }
  volume.integrate(depth, k, pose, &red);
  volume.integrate(depth, k, pose, &blue);
  const TriangleMesh mesh = volume.extract_triangle_mesh();
  ASSERT_TRUE(mesh.has_vertex_colors());
  ASSERT_GT(mesh.num_vertices(), 100);
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    EXPECT_EQ(mesh.vertex_colors()(v, 0), 100);
    EXPECT_EQ(mesh.vertex_colors()(v, 1), 0);
    EXPECT_EQ(mesh.vertex_colors()(v, 2), 50);
  }
}

TEST(TsdfVolume, RejectsBadInput) {
  TsdfVolumeOptions o = sphere_volume_options();
  o.dims = {16, 16, 16};
  TsdfVolume volume(o);
  const PinholeCameraIntrinsic k;  // 640×480
  const Eigen::Matrix4d pose = orbit_pose(0, 8, 0.6, kCentre);
  EXPECT_THROW(volume.integrate(DepthImage(320, 240), k, pose), Error);
  try {
    volume.integrate(DepthImage(640, 479), k, pose);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "depth image");
    EXPECT_NE(std::string(e.what()).find("640x479"), std::string::npos) << e.what();
  }
  const ColorImage small(10, 10, 3);
  EXPECT_THROW(volume.integrate(DepthImage(640, 480), k, pose, &small), InputError);
  Eigen::Matrix4d scaled = pose;
  scaled.topLeftCorner<3, 3>() *= 2.0;
  EXPECT_THROW(volume.integrate(DepthImage(640, 480), k, scaled), InputError);
  Eigen::Matrix4d bad = pose;
  bad(0, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(volume.integrate(DepthImage(640, 480), k, bad), InputError);
  EXPECT_THROW(volume.raycast(k, bad), InputError);
  EXPECT_THROW(volume.tsdf(16, 0, 0), Error);
  EXPECT_THROW(volume.weight(0, -1, 0), Error);

  TsdfVolumeOptions z = o;
  z.dims = {0, 4, 4};
  EXPECT_THROW(TsdfVolume{z}, Error);
  z = o;
  z.voxel_size = 0;
  EXPECT_THROW(TsdfVolume{z}, Error);
  z = o;
  z.truncation = -1;
  EXPECT_THROW(TsdfVolume{z}, Error);
  z = o;
  z.max_weight = 0.5f;
  EXPECT_THROW(TsdfVolume{z}, Error);
  z = o;
  z.dims = {4096, 4096, 4096};
  EXPECT_THROW(TsdfVolume{z}, Error);
  // NaN and out-of-range depths are ignored, not fused.
  DepthImage junk(640, 480, 1, std::numeric_limits<float>::quiet_NaN());
  junk.at(5, 5) = 1e9f;
  volume.integrate(junk, k, pose);
  EXPECT_TRUE(volume.extract_triangle_mesh().empty());
}

}  // namespace
}  // namespace mrf3d

// RaycastingScene and shade_color against analytic geometry: a fine icosphere (depth bounded by the circumscribed
// and inscribed spheres), a tilted plane (exact depth and normal), and a turntable pose versus a pre-rotated mesh.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <map>
#include <utility>
#include <vector>

#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/sensor/shade_color.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

// Icosphere of `radius` about `center`: the icosahedron split `levels` times, every vertex on the sphere.
TriangleMesh make_icosphere(int levels, double radius, const Eigen::Vector3d& center) {
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, p, 0},  {1, p, 0},  {-1, -p, 0}, {1, -p, 0}, {0, -1, p},  {0, 1, p},
                                    {0, -1, -p}, {0, 1, -p}, {p, 0, -1},  {p, 0, 1},  {-p, 0, -1}, {-p, 0, 1}};
  for (auto& x : v) x.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> g;
    g.reserve(f.size() * 4);
    for (const auto& t : f) {
      const int a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      g.push_back({t[0], a, c});
      g.push_back({t[1], b, a});
      g.push_back({t[2], c, b});
      g.push_back({a, b, c});
    }
    f.swap(g);
  }
  Points3f vert(static_cast<Eigen::Index>(v.size()), 3);
  for (std::size_t i = 0; i < v.size(); ++i)
    vert.row(static_cast<Eigen::Index>(i)) = (center + radius * v[i]).cast<float>().transpose();
  Triangles3i tri(static_cast<Eigen::Index>(f.size()), 3);
  for (std::size_t i = 0; i < f.size(); ++i) tri.row(static_cast<Eigen::Index>(i)) = f[i].transpose();
  return TriangleMesh(vert, tri);
}

// Two triangles spanning the square of half-size `half` about `p0` in the plane with normal `n`.
TriangleMesh make_plane(const Eigen::Vector3d& p0, const Eigen::Vector3d& n, double half) {
  const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a).normalized();
  Points3f v(4, 3);
  v.row(0) = (p0 - half * a - half * b).cast<float>().transpose();
  v.row(1) = (p0 + half * a - half * b).cast<float>().transpose();
  v.row(2) = (p0 + half * a + half * b).cast<float>().transpose();
  v.row(3) = (p0 - half * a + half * b).cast<float>().transpose();
  Triangles3i f(2, 3);
  f << 0, 1, 2, 0, 2, 3;
  return TriangleMesh(v, f);
}

// First intersection parameter of the ray o + t·d with a sphere, or +inf.
double ray_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c, double r) {
  const Eigen::Vector3d oc = o - c;
  const double a = d.squaredNorm(), b = d.dot(oc), q = oc.squaredNorm() - r * r;
  const double disc = b * b - a * q;
  if (disc < 0) return std::numeric_limits<double>::infinity();
  return (-b - std::sqrt(disc)) / a;
}

// Camera-frame ray K⁻¹ [u v 1] of pixel (u, v).
Eigen::Vector3d pixel_ray(const PinholeCameraIntrinsic& in, int u, int v) {
  return {(u - in.cx()) / in.fx(), (v - in.cy()) / in.fy(), 1.0};
}

bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

}  // namespace

TEST(RaycastingScene, EmptyMeshThrows) {
  EXPECT_THROW(RaycastingScene{TriangleMesh()}, Error);
  Points3f v = Points3f::Zero(3, 3);
  EXPECT_THROW(RaycastingScene{TriangleMesh(v, Triangles3i(0, 3))}, Error);
}

TEST(RaycastingScene, RejectsBadPoses) {
  const RaycastingScene scene(make_plane({0, 0, 2}, {0, 0, 1}, 1));
  const PinholeCameraIntrinsic in(64, 48, 50, 50, 31.5, 23.5);
  Eigen::Matrix4d bad = Eigen::Matrix4d::Identity();
  bad(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(scene.render(in, bad), InputError);
  bad = Eigen::Matrix4d::Identity();
  bad(3, 0) = 1;  // projective, not affine
  EXPECT_THROW(scene.render(in, Eigen::Matrix4d::Identity(), bad), InputError);
  bad = Eigen::Matrix4d::Identity();
  bad(1, 1) = 0;  // singular
  EXPECT_THROW(scene.render(in, Eigen::Matrix4d::Identity(), bad), InputError);
}

// Depth of a fine icosphere lies between the depths of its circumscribed sphere (radius r, every vertex on it)
// and its inscribed sphere (radius = the smallest face-plane distance from the centre): the polyhedron is convex
// and sandwiched between the two balls. Hit/miss must match the analytic silhouette outside that rim annulus.
TEST(RaycastingScene, SphereDepthWithinTessellationBound) {
  const double r = 0.3;
  const Eigen::Vector3d c(0.05, -0.03, 1.5);
  const TriangleMesh mesh = make_icosphere(5, r, c);
  ASSERT_EQ(mesh.num_triangles(), 20480);
  double r_in = r;
  for (Eigen::Index t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::Vector3d a = mesh.vertices().row(mesh.triangles()(t, 0)).cast<double>().transpose() - c;
    const Eigen::Vector3d b = mesh.vertices().row(mesh.triangles()(t, 1)).cast<double>().transpose() - c;
    const Eigen::Vector3d e = mesh.vertices().row(mesh.triangles()(t, 2)).cast<double>().transpose() - c;
    r_in = std::min(r_in, std::abs((b - a).cross(e - a).normalized().dot(a)));
  }
  ASSERT_LT(r_in, r);
  ASSERT_GT(r_in, r * (1 - 1e-3));  // level 5: faces are ~1.2° across, so the gap is ~2e-4 r
  // The tessellated normal deviates from the sphere normal by at most the face's angular size.
  const double max_normal_angle = 2.5 * std::acos(r_in / r);

  const RaycastingScene scene(mesh);
  const PinholeCameraIntrinsic in;  // Kinect 640×480
  const DepthRender out = scene.render(in, Eigen::Matrix4d::Identity());
  ASSERT_EQ(out.depth.width(), 640);
  ASSERT_EQ(out.normals.channels(), 3);
  int hits = 0, rim = 0;
  for (int v = 0; v < in.height(); ++v)
    for (int u = 0; u < in.width(); ++u) {
      const Eigen::Vector3d d = pixel_ray(in, u, v);
      const double t_out = ray_sphere(Eigen::Vector3d::Zero(), d, c, r);
      const double t_in = ray_sphere(Eigen::Vector3d::Zero(), d, c, r_in);
      const float z = out.depth.at(u, v);
      const int id = out.triangle_id.at(u, v);
      if (std::isinf(t_out)) {
        EXPECT_EQ(z, 0.0f) << u << "," << v;
        EXPECT_EQ(id, -1);
        continue;
      }
      if (std::isinf(t_in)) {  // rim annulus: either is right
        ++rim;
        continue;
      }
      ++hits;
      ASSERT_GT(z, 0.0f) << "miss inside the silhouette at " << u << "," << v;
      EXPECT_GE(z, t_out * (1 - 1e-5)) << u << "," << v;
      EXPECT_LE(z, t_in * (1 + 1e-5)) << u << "," << v;
      // The triangle id names the triangle that was hit: the hit point lies in its plane.
      ASSERT_GE(id, 0);
      ASSERT_LT(id, mesh.num_triangles());
      const Eigen::Vector3d p = z * d;
      const Eigen::Vector3d a = mesh.vertices().row(mesh.triangles()(id, 0)).cast<double>().transpose();
      const Eigen::Vector3d b = mesh.vertices().row(mesh.triangles()(id, 1)).cast<double>().transpose();
      const Eigen::Vector3d e = mesh.vertices().row(mesh.triangles()(id, 2)).cast<double>().transpose();
      const Eigen::Vector3d fn = (b - a).cross(e - a).normalized();
      EXPECT_LT(std::abs(fn.dot(p - a)), 1e-5) << u << "," << v;
      // Normal: unit, facing the camera, close to the sphere normal, and exactly the face normal.
      const Eigen::Vector3d n(out.normals.at(u, v, 0), out.normals.at(u, v, 1), out.normals.at(u, v, 2));
      EXPECT_NEAR(n.norm(), 1.0, 1e-5);
      EXPECT_LT(n.dot(d), 0.0);
      EXPECT_GT(std::abs(n.dot(fn)), 1 - 1e-5);
      EXPECT_LT(std::acos(std::min(1.0, n.dot((p - c).normalized()))), max_normal_angle) << u << "," << v;
    }
  EXPECT_GT(hits, 20000);  // the sphere covers ~10 % of the image
  EXPECT_LT(rim, hits / 50);
}

TEST(RaycastingScene, TiltedPlaneDepthAndNormalAreExact) {
  // A plane 2.2 m ahead, tilted 40° about x and 25° about y, seen from a camera that is itself moved and turned.
  const Eigen::Vector3d p0(0.3, -0.2, 2.2);
  const Eigen::Vector3d n_w = (Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(0.44, Eigen::Vector3d::UnitY()) * Eigen::Vector3d(0, 0, -1))
                                  .normalized();
  const RaycastingScene scene(make_plane(p0, n_w, 8.0));
  const Eigen::Matrix4d cam = look_at({0.1, 0.05, 0.0}, {0.25, -0.1, 2.0}, {0, -1, 0});
  const PinholeCameraIntrinsic in(320, 240, 300, 310, 160.3, 118.9);
  const DepthRender out = scene.render(in, cam);
  const Eigen::Matrix3d rot = cam.topLeftCorner<3, 3>();
  const Eigen::Vector3d o = cam.topRightCorner<3, 1>();
  Eigen::Vector3d n_c = rot.transpose() * n_w;
  double worst = 0;
  for (int v = 0; v < in.height(); ++v)
    for (int u = 0; u < in.width(); ++u) {
      const Eigen::Vector3d d_c = pixel_ray(in, u, v);
      const Eigen::Vector3d d_w = rot * d_c;
      const double t = n_w.dot(p0 - o) / n_w.dot(d_w);  // z-depth, as d_c.z = 1
      ASSERT_GT(t, 0);
      const float z = out.depth.at(u, v);
      ASSERT_GT(z, 0.0f) << u << "," << v;
      worst = std::max(worst, std::abs(z - t) / t);
      const Eigen::Vector3d n(out.normals.at(u, v, 0), out.normals.at(u, v, 1), out.normals.at(u, v, 2));
      const Eigen::Vector3d expect = n_c.dot(d_c) < 0 ? n_c : Eigen::Vector3d(-n_c);
      EXPECT_LT((n - expect).norm(), 1e-5) << u << "," << v;
    }
  EXPECT_LT(worst, 1e-5);
}

// Rendering with object_to_world = a turntable pose equals rendering the pre-rotated mesh.
TEST(RaycastingScene, ObjectPoseEqualsPreTransformedMesh) {
  // An off-centre ellipsoid (so a rotation about the pivot visibly changes the view).
  TriangleMesh base = make_icosphere(sanitized() ? 3 : 4, 1.0, Eigen::Vector3d::Zero());
  Points3f v = base.vertices();
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    v.row(i) = Eigen::RowVector3f(0.25f * v(i, 0) + 0.1f, 0.12f * v(i, 1), 0.08f * v(i, 2) + 0.05f);
  const TriangleMesh mesh(v, base.triangles());
  const RaycastingScene scene(mesh);

  const Eigen::Vector3d pivot(0.02, 0, 0);
  const CameraTrajectory poses = turntable_object_poses(pivot, Eigen::Vector3d::UnitY(), 7);
  const Eigen::Matrix4d obj = poses[2];
  Points3f moved(v.rows(), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    moved.row(i) = (obj * Eigen::Vector4d(v(i, 0), v(i, 1), v(i, 2), 1)).head<3>().cast<float>().transpose();
  const RaycastingScene moved_scene(TriangleMesh(moved, base.triangles()));

  const Eigen::Matrix4d cam = look_at({0.3, 0.4, -0.9}, {0.05, 0, 0}, {0, 1, 0});
  const PinholeCameraIntrinsic in(320, 240, 262.5, 262.5, 159.5, 119.5);
  const DepthRender a = scene.render(in, cam, obj);
  const DepthRender b = moved_scene.render(in, cam);
  const DepthRender unrotated = scene.render(in, cam);
  int both = 0, mismatch = 0, same_id = 0, differs_from_unrotated = 0;
  for (int y = 0; y < in.height(); ++y)
    for (int x = 0; x < in.width(); ++x) {
      const float za = a.depth.at(x, y), zb = b.depth.at(x, y);
      if ((za > 0) != (zb > 0)) {
        ++mismatch;
        continue;
      }
      if ((za > 0) != (unrotated.depth.at(x, y) > 0) || std::abs(za - unrotated.depth.at(x, y)) > 1e-3)
        ++differs_from_unrotated;
      if (za == 0) continue;
      ++both;
      // Float rounding differs between moving the rays and moving the vertices; along the ray it grows as
      // 1/cos(incidence), so grazing rim hits get a proportionally wider tolerance.
      const Eigen::Vector3d ray = pixel_ray(in, x, y).normalized();
      const double cos_inc =
          std::abs(ray.dot(Eigen::Vector3d(b.normals.at(x, y, 0), b.normals.at(x, y, 1), b.normals.at(x, y, 2))));
      EXPECT_NEAR(za, zb, 1e-5 * zb / std::max(cos_inc, 0.01)) << x << "," << y;
      if (a.triangle_id.at(x, y) == b.triangle_id.at(x, y)) {
        ++same_id;
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a.normals.at(x, y, c), b.normals.at(x, y, c), 1e-4);
      }
    }
  EXPECT_GT(both, 3000);
  EXPECT_LE(mismatch, both / 1000 + 2);  // numerically different rays may flip a rim pixel or two
  EXPECT_GT(same_id, both * 0.99);
  EXPECT_GT(differs_from_unrotated, 1000);  // the pose does change the view
  RecordProperty("rim_mismatches", mismatch);
}

TEST(RaycastingScene, CastRaysMatchesAnalyticSphere) {
  const double r = 0.5;
  const Eigen::Vector3d c(0, 0, 0);
  const TriangleMesh mesh = make_icosphere(4, r, c);
  const RaycastingScene scene(mesh);
  EXPECT_EQ(scene.mesh().num_triangles(), mesh.num_triangles());
  Points3f o(4, 3), d(4, 3);
  o << 0, 0, -2, 3, 0, 0, 0, 0, -2, 0, 2, 0;
  d << 0, 0, 1, -2, 0, 0, 0, 1, 0, 0, -0.5f, 0;  // hit, hit with |d|=2, miss, hit with |d|=0.5
  const Eigen::VectorXf t = scene.cast_rays(o, d);
  ASSERT_EQ(t.size(), 4);
  // Vertices (0, ±r, 0) etc. lie on the axes of the icosahedron? Not exactly; allow the tessellation gap.
  EXPECT_NEAR(t[0], 1.5, 0.01);
  EXPECT_NEAR(t[1], 2.5 / 2, 0.01 / 2);
  EXPECT_TRUE(std::isinf(t[2]));
  EXPECT_NEAR(t[3], 1.5 / 0.5, 0.01 / 0.5);
  EXPECT_THROW(scene.cast_rays(o, Points3f(3, 3)), InputError);
  o(1, 1) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(scene.cast_rays(o, d), Error);
}

TEST(ShadeColor, HeadLightLambertWithAmbient) {
  const PinholeCameraIntrinsic in(80, 60, 70, 70, 39.5, 29.5);
  // Frontal plane: the centre pixel's ray is along the normal, so it gets the full base colour.
  const TriangleMesh plane = make_plane({0, 0, 1.5}, {0, 0, -1}, 0.4);
  const RaycastingScene scene(plane);
  const DepthRender r = scene.render(in, Eigen::Matrix4d::Identity());
  ColorImage img = shade_color(r, plane);
  ASSERT_EQ(img.channels(), 3);
  ASSERT_EQ(img.width(), 80);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(img.at(39, 29, c), 180);  // grey, cos ≈ 1 (the ray is 0.5 px off-axis)
  EXPECT_EQ(img.at(0, 0, 0), 0);  // the 0.8 m plane does not reach the corners at 1.5 m: black
  // Off-centre pixel on the plane: 180 · (0.2 + 0.8 cos θ), θ between its ray and the normal.
  {
    const int u = 52, v = 20;
    ASSERT_GT(r.depth.at(u, v), 0.0f);
    const Eigen::Vector3d d = pixel_ray(in, u, v).normalized();
    EXPECT_NEAR(img.at(u, v, 1), 180 * (0.2 + 0.8 * d.z()), 0.51);
  }
  // With vertex colours: the flat triangle colour is the mean of its three vertex colours.
  TriangleMesh coloured = plane;
  Colors3u8 col(4, 3);
  col << 255, 0, 0, 0, 255, 0, 0, 0, 255, 30, 60, 90;
  coloured.set_vertex_colors(col);
  img = shade_color(r, coloured);
  const int id = r.triangle_id.at(39, 29);
  ASSERT_GE(id, 0);
  for (int c = 0; c < 3; ++c) {
    const double mean =
        (col(plane.triangles()(id, 0), c) + col(plane.triangles()(id, 1), c) + col(plane.triangles()(id, 2), c)) / 3.0;
    EXPECT_NEAR(img.at(39, 29, c), mean, 0.51);
  }
  // Triangle ids out of range for the mesh are an input error.
  DepthRender wrong = r;
  wrong.triangle_id.at(39, 29) = 5;
  EXPECT_THROW(shade_color(wrong, plane), InputError);
}

// Camera trajectories: look_at frames, orbit radius and jitter, turntable closure, random view bands.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <numbers>

#include "mrf3d/sensor/capture_trajectory.h"
#include "mrf3d/util/error.h"

using namespace mrf3d;

namespace {

void expect_rigid(const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
  EXPECT_EQ(m.row(3), Eigen::RowVector4d(0, 0, 0, 1));
}

double elevation_deg(const Eigen::Vector3d& eye, const Eigen::Vector3d& center) {
  const Eigen::Vector3d d = eye - center;
  return std::asin(d.y() / d.norm()) * 180 / std::numbers::pi;
}

}  // namespace

TEST(LookAt, ZAxisPointsAtTargetAndImageUpFollowsUp) {
  const Eigen::Vector3d eye(1, 2, 3), target(-0.5, 0.2, 0.7), up(0, 1, 0);
  const Eigen::Matrix4d pose = look_at(eye, target, up);
  expect_rigid(pose);
  EXPECT_LT((pose.topRightCorner<3, 1>() - eye).norm(), 1e-15);
  const Eigen::Vector3d z = pose.block<3, 1>(0, 2);
  EXPECT_LT((z - (target - eye).normalized()).norm(), 1e-12);
  // Open3D convention: camera y is image-down, so it points against up; x is horizontal here.
  const Eigen::Vector3d x_axis = pose.block<3, 1>(0, 0), y_axis = pose.block<3, 1>(0, 1);
  EXPECT_LT(y_axis.dot(up), 0);
  EXPECT_NEAR(x_axis.dot(up), 0, 1e-12);
  // The target projects to the image centre: in camera coordinates it lies on +z.
  const Eigen::Vector3d t_cam = (pose.inverse() * target.homogeneous()).head<3>();
  EXPECT_NEAR(t_cam.x(), 0, 1e-12);
  EXPECT_NEAR(t_cam.y(), 0, 1e-12);
  EXPECT_NEAR(t_cam.z(), (target - eye).norm(), 1e-12);
  // A standard case: looking down −z with up +y gives x = +x, y = −y.
  const Eigen::Matrix4d std_pose = look_at({0, 0, 1}, {0, 0, 0}, {0, 1, 0});
  EXPECT_LT((std_pose.block<3, 1>(0, 0) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((std_pose.block<3, 1>(0, 1) + Eigen::Vector3d::UnitY()).norm(), 1e-12);
}

TEST(LookAt, DegenerateInputs) {
  EXPECT_THROW(look_at({1, 1, 1}, {1, 1, 1}, {0, 1, 0}), InputError);
  EXPECT_THROW(look_at({std::nan(""), 0, 0}, {1, 1, 1}, {0, 1, 0}), InputError);
  // up parallel to the view direction: still a valid rigid frame looking at the target.
  const Eigen::Matrix4d pose = look_at({0, 2, 0}, {0, 0, 0}, {0, 1, 0});
  expect_rigid(pose);
  EXPECT_LT((pose.block<3, 1>(0, 2) + Eigen::Vector3d::UnitY()).norm(), 1e-12);
}

TEST(OrbitTrajectory, RadiusElevationAndSpacing) {
  const Eigen::Vector3d c(0.1, -0.2, 0.5);
  Rng rng(1);
  const CameraTrajectory poses = orbit_trajectory(c, 0.8, 30, 12, 0.0, rng);
  ASSERT_EQ(poses.size(), 12u);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    expect_rigid(poses[i]);
    const Eigen::Vector3d eye = poses[i].topRightCorner<3, 1>();
    EXPECT_NEAR((eye - c).norm(), 0.8, 1e-12);
    EXPECT_NEAR(elevation_deg(eye, c), 30, 1e-9);
    EXPECT_LT((poses[i].block<3, 1>(0, 2) - (c - eye).normalized()).norm(), 1e-12);
    // Consecutive eyes are 30° apart in azimuth.
    const Eigen::Vector3d next = poses[(i + 1) % poses.size()].topRightCorner<3, 1>();
    const Eigen::Vector2d a(eye.x() - c.x(), eye.z() - c.z()), b(next.x() - c.x(), next.z() - c.z());
    EXPECT_NEAR(std::acos(a.normalized().dot(b.normalized())) * 180 / std::numbers::pi, 30, 1e-9);
  }
}

TEST(OrbitTrajectory, JitterIsSeededAndSmall) {
  const Eigen::Vector3d c(0, 0, 0);
  Rng a(5), b(5), d(6);
  const CameraTrajectory pa = orbit_trajectory(c, 1.0, 20, 50, 0.005, a);
  const CameraTrajectory pb = orbit_trajectory(c, 1.0, 20, 50, 0.005, b);
  const CameraTrajectory pd = orbit_trajectory(c, 1.0, 20, 50, 0.005, d);
  double max_dev = 0, sum_sq = 0;
  for (std::size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pa[i], pb[i]);
    expect_rigid(pa[i]);
    const double dev = pa[i].topRightCorner<3, 1>().norm() - 1.0;
    max_dev = std::max(max_dev, std::abs(dev));
    sum_sq += dev * dev;
  }
  EXPECT_NE(pa[3], pd[3]);
  EXPECT_LT(max_dev, 0.005 * 5);
  EXPECT_GT(std::sqrt(sum_sq / pa.size()), 0.001);  // the jitter is really there
}

TEST(OrbitTrajectory, RejectsBadArguments) {
  Rng rng(1);
  EXPECT_THROW(orbit_trajectory({0, 0, 0}, 0.0, 0, 10, 0, rng), InputError);
  EXPECT_THROW(orbit_trajectory({0, 0, 0}, 1.0, 0, 0, 0, rng), InputError);
  EXPECT_THROW(orbit_trajectory({0, 0, 0}, 1.0, 90, 10, 0, rng), InputError);
  EXPECT_THROW(orbit_trajectory({0, 0, 0}, 1.0, 0, 10, -0.1, rng), InputError);
}

TEST(TurntableObjectPoses, FullTurnReturnsToIdentity) {
  const Eigen::Vector3d pivot(0.2, 0.0, 1.5), axis(0, 1, 0);
  const int n = 36;
  const CameraTrajectory poses = turntable_object_poses(pivot, axis, n);
  ASSERT_EQ(poses.size(), static_cast<std::size_t>(n));
  EXPECT_LT((poses[0] - Eigen::Matrix4d::Identity()).norm(), 1e-15);
  Eigen::Matrix4d step_product = Eigen::Matrix4d::Identity();
  for (int i = 0; i < n; ++i) {
    expect_rigid(poses[i]);
    // The pivot stays put and points on the axis through it do not move.
    EXPECT_LT((poses[i] * pivot.homogeneous() - pivot.homogeneous()).norm(), 1e-12);
    EXPECT_LT((poses[i] * (pivot + 0.3 * axis).homogeneous() - (pivot + 0.3 * axis).homogeneous()).norm(), 1e-12);
    // Frame i turns by 360°·i/n about +y.
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(poses[i].topLeftCorner<3, 3>()));
    if (i > 0) {
      const double deg = aa.angle() * 180 / std::numbers::pi * (aa.axis().dot(axis) > 0 ? 1 : -1);
      EXPECT_NEAR(std::fmod(deg + 360, 360), 360.0 * i / n, 1e-9) << i;
    }
    step_product = poses[1] * step_product;
  }
  // n steps of one frame = a full turn = the identity.
  EXPECT_LT((step_product - Eigen::Matrix4d::Identity()).norm(), 1e-12);
  EXPECT_THROW(turntable_object_poses(pivot, Eigen::Vector3d::Zero(), n), InputError);
  EXPECT_THROW(turntable_object_poses(pivot, axis, 0), InputError);
}

TEST(RandomViewTrajectory, EyesInBandLookingAtCenter) {
  const Eigen::Vector3d c(0.3, 0.1, -0.2);
  Rng rng(17);
  const CameraTrajectory poses = random_view_trajectory(c, 1.2, 400, 10, 60, rng);
  ASSERT_EQ(poses.size(), 400u);
  double min_el = 90, max_el = -90, mean_x = 0, mean_z = 0;
  for (const auto& p : poses) {
    expect_rigid(p);
    const Eigen::Vector3d eye = p.topRightCorner<3, 1>();
    EXPECT_NEAR((eye - c).norm(), 1.2, 1e-12);
    const double el = elevation_deg(eye, c);
    min_el = std::min(min_el, el);
    max_el = std::max(max_el, el);
    EXPECT_LT((p.block<3, 1>(0, 2) - (c - eye).normalized()).norm(), 1e-12);
    mean_x += (eye.x() - c.x()) / poses.size();
    mean_z += (eye.z() - c.z()) / poses.size();
  }
  EXPECT_GE(min_el, 10 - 1e-9);
  EXPECT_LE(max_el, 60 + 1e-9);
  EXPECT_LT(min_el, 15);  // the band is covered, not a single elevation
  EXPECT_GT(max_el, 55);
  EXPECT_LT(std::hypot(mean_x, mean_z), 0.15);  // azimuths spread all around
  // Area-uniform: the fraction of eyes above 35° equals the band area fraction (sin 60 − sin 35)/(sin 60 − sin 10).
  int above = 0;
  for (const auto& p : poses) above += elevation_deg(p.topRightCorner<3, 1>(), c) > 35;
  const double s = std::sin(std::numbers::pi / 180 * 60), m = std::sin(std::numbers::pi / 180 * 35),
               l = std::sin(std::numbers::pi / 180 * 10);
  const double frac = (s - m) / (s - l);
  EXPECT_NEAR(above / 400.0, frac, 4 * std::sqrt(frac * (1 - frac) / 400));
  Rng again(17);
  EXPECT_EQ(random_view_trajectory(c, 1.2, 400, 10, 60, again)[123], poses[123]);
  EXPECT_THROW(random_view_trajectory(c, 1.2, 10, 60, 10, rng), InputError);
  EXPECT_TRUE(random_view_trajectory(c, 1.2, 0, 10, 60, rng).empty());
}

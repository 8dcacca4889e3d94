#include "mrf3d/sensor/capture_trajectory.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

void require(bool ok, const char* function, const std::string& problem) {
  if (!ok) throw InputError(function, "", problem);
}

Eigen::Vector3d on_sphere(const Eigen::Vector3d& center, double radius, double elevation, double azimuth) {
  return center + radius * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth), std::sin(elevation),
                                           std::cos(elevation) * std::sin(azimuth));
}

}  // namespace

Eigen::Matrix4d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  require(eye.allFinite() && target.allFinite() && up.allFinite(), "look_at", "eye, target and up must be finite");
  const Eigen::Vector3d forward = target - eye;
  require(forward.norm() > 1e-12, "look_at", "eye and target coincide");
  const Eigen::Vector3d z = forward.normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-9 * std::max(1.0, up.norm())) {
    // up is zero or parallel to the viewing direction: use the world axis least aligned with z instead.
    Eigen::Index k;
    z.cwiseAbs().minCoeff(&k);
    x = z.cross(Eigen::Vector3d::Unit(k));
  }
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // image down = −up (projected)
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  pose.block<3, 1>(0, 0) = x;
  pose.block<3, 1>(0, 1) = y;
  pose.block<3, 1>(0, 2) = z;
  pose.block<3, 1>(0, 3) = eye;
  return pose;
}

CameraTrajectory orbit_trajectory(const Eigen::Vector3d& center, double radius, double elevation_deg, int frames,
                                  double jitter_m, Rng& rng) {
  require(center.allFinite(), "orbit_trajectory", "center must be finite");
  require(radius > 0 && std::isfinite(radius), "orbit_trajectory", "radius must be positive and finite");
  require(std::abs(elevation_deg) < 90, "orbit_trajectory", "elevation_deg must be in (-90, 90)");
  require(frames >= 1, "orbit_trajectory", "frames must be at least 1, got " + std::to_string(frames));
  require(jitter_m >= 0 && jitter_m < radius, "orbit_trajectory", "jitter_m must be in [0, radius)");
  std::normal_distribution<double> gauss(0.0, jitter_m);
  auto jitter = [&] {
    if (jitter_m == 0) return Eigen::Vector3d::Zero().eval();
    const double a = gauss(rng), b = gauss(rng), c = gauss(rng);
    return Eigen::Vector3d(a, b, c);
  };
  CameraTrajectory poses;
  poses.reserve(static_cast<std::size_t>(frames));
  const double elevation = elevation_deg * kDegToRad;
  for (int i = 0; i < frames; ++i) {
    const double azimuth = 2 * std::numbers::pi * i / frames;
    const Eigen::Vector3d eye = on_sphere(center, radius, elevation, azimuth) + jitter();
    const Eigen::Vector3d target = center + jitter();
    poses.push_back(look_at(eye, target, Eigen::Vector3d::UnitY()));
  }
  return poses;
}

CameraTrajectory turntable_object_poses(const Eigen::Vector3d& pivot, const Eigen::Vector3d& axis, int frames) {
  require(pivot.allFinite() && axis.allFinite(), "turntable_object_poses", "pivot and axis must be finite");
  require(axis.norm() > 1e-12, "turntable_object_poses", "axis must be non-zero");
  require(frames >= 1, "turntable_object_poses", "frames must be at least 1, got " + std::to_string(frames));
  const Eigen::Vector3d a = axis.normalized();
  CameraTrajectory poses;
  poses.reserve(static_cast<std::size_t>(frames));
  for (int i = 0; i < frames; ++i) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(2 * std::numbers::pi * i / frames, a).toRotationMatrix();
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    pose.topLeftCorner<3, 3>() = r;
    pose.topRightCorner<3, 1>() = pivot - r * pivot;  // rotation about the line through pivot
    poses.push_back(pose);
  }
  return poses;
}

CameraTrajectory random_view_trajectory(const Eigen::Vector3d& center, double radius, int views,
                                        double min_elevation_deg, double max_elevation_deg, Rng& rng) {
  require(center.allFinite(), "random_view_trajectory", "center must be finite");
  require(radius > 0 && std::isfinite(radius), "random_view_trajectory", "radius must be positive and finite");
  require(views >= 0, "random_view_trajectory", "views must be non-negative, got " + std::to_string(views));
  require(min_elevation_deg >= -90 && max_elevation_deg <= 90 && min_elevation_deg <= max_elevation_deg,
          "random_view_trajectory", "need -90 <= min_elevation_deg <= max_elevation_deg <= 90");
  // Uniform on the band's area: sin(elevation) is uniform, azimuth is uniform.
  std::uniform_real_distribution<double> s(std::sin(min_elevation_deg * kDegToRad),
                                           std::sin(max_elevation_deg * kDegToRad));
  std::uniform_real_distribution<double> azimuth(0.0, 2 * std::numbers::pi);
  CameraTrajectory poses;
  poses.reserve(static_cast<std::size_t>(views));
  for (int i = 0; i < views; ++i) {
    const double elevation = std::asin(std::clamp(s(rng), -1.0, 1.0));
    const double phi = azimuth(rng);
    poses.push_back(look_at(on_sphere(center, radius, elevation, phi), center, Eigen::Vector3d::UnitY()));
  }
  return poses;
}

}  // namespace mrf3d

#pragma once
// Analytic test scene for the fusion tests: depth images of a sphere by ray–sphere intersection, and orbit poses.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "mrf3d/geometry/image.h"
#include "mrf3d/geometry/pinhole_camera_intrinsic.h"

namespace mrf3d::test {

// Camera-to-world pose at `eye` looking at `target` (camera z forward, x right, y down).
inline Eigen::Matrix4d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d up(0, 0, 1);
  if (std::abs(z.dot(up)) > 0.95) up = Eigen::Vector3d(0, 1, 0);
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<3, 1>(0, 0) = x;
  m.block<3, 1>(0, 1) = y;
  m.block<3, 1>(0, 2) = z;
  m.block<3, 1>(0, 3) = eye;
  return m;
}

// Pose `index` of `count` on an orbit of `radius` around `centre`, elevations alternating around the equator.
inline Eigen::Matrix4d orbit_pose(int index, int count, double radius, const Eigen::Vector3d& centre) {
  const double az = 2.0 * M_PI * index / count;
  const double el = (index % 3 - 1) * 0.5;  // −0.5, 0, +0.5 rad
  const Eigen::Vector3d eye =
      centre + radius * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  return look_at(eye, centre);
}

// Depth (camera z, metres) of a sphere seen from camera_to_world; 0 where the ray misses.
inline DepthImage render_sphere(const PinholeCameraIntrinsic& k, const Eigen::Matrix4d& camera_to_world,
                                const Eigen::Vector3d& centre, double radius) {
  DepthImage depth(k.width(), k.height(), 1, 0.0f);
  const Eigen::Matrix3d r = camera_to_world.topLeftCorner<3, 3>();
  const Eigen::Vector3d eye = camera_to_world.topRightCorner<3, 1>();
  for (int v = 0; v < k.height(); ++v)
    for (int u = 0; u < k.width(); ++u) {
      const Eigen::Vector3d d = r * Eigen::Vector3d((u - k.cx()) / k.fx(), (v - k.cy()) / k.fy(), 1.0);
      const Eigen::Vector3d oc = eye - centre;
      const double a = d.squaredNorm(), b = 2 * oc.dot(d), c = oc.squaredNorm() - radius * radius;
      const double disc = b * b - 4 * a * c;
      if (disc < 0) continue;
      const double s = (-b - std::sqrt(disc)) / (2 * a);  // camera z, since d.z = 1 in the camera frame
      if (s > 0) depth.at(u, v) = static_cast<float>(s);
    }
  return depth;
}

}  // namespace mrf3d::test

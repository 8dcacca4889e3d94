#pragma once
// Camera trajectories for simulated captures. Poses are camera-to-world 4×4 matrices in the Open3D convention
// (camera looks along +z, x right, y down). World "up" is +y of the object frame unless stated.
#include <Eigen/Core>

#include "mrf3d/geometry/camera_trajectory.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

// Camera at `eye` looking at `target`, with image-up roughly along `up`: z = (target − eye)/|…|, x = z × up
// normalised, y = z × x (image down). If up is zero or parallel to the view direction, the world axis least
// aligned with it is used instead. Throws mrf3d::InputError if eye == target or an input is not finite.
Eigen::Matrix4d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

// Hand-held orbit: `frames` poses on a circle of `radius` around `center` at `elevation_deg` above the horizontal,
// with a small seeded hand jitter (jitter_m in position, looking at a jittered target). Frame i is at azimuth
// 2π·i/frames in the horizontal (x–z) plane, eye = center + radius·(cos e cos φ, sin e, cos e sin φ) plus an
// N(0, jitter_m²) offset per axis; the target gets its own N(0, jitter_m²) offset. Up is +y. Throws
// mrf3d::InputError unless radius > 0, |elevation_deg| < 90, frames >= 1 and 0 <= jitter_m < radius.
CameraTrajectory orbit_trajectory(const Eigen::Vector3d& center, double radius, double elevation_deg, int frames,
                                  double jitter_m, Rng& rng);

// Turntable: the camera is fixed at `camera_to_world`; the object turns about the vertical axis (world +y for
// `axis`) through `pivot`, one full turn over `frames`. Returns the object-to-world pose of each frame: frame i
// rotates by 2π·i/frames about the line through pivot along axis (frame 0 is the identity, and one more step
// would bring it back to the identity). Throws mrf3d::InputError if axis is zero or frames < 1.
CameraTrajectory turntable_object_poses(const Eigen::Vector3d& pivot, const Eigen::Vector3d& axis, int frames);

// K random partial views: eyes uniformly on the sphere band of `radius` about `center` with elevation in
// [min_elevation_deg, max_elevation_deg] (area-uniform: sin(elevation) and azimuth uniform), each looking at
// `center` with up +y. Throws mrf3d::InputError unless radius > 0, views >= 0 and
// -90 <= min_elevation_deg <= max_elevation_deg <= 90.
CameraTrajectory random_view_trajectory(const Eigen::Vector3d& center, double radius, int views,
                                        double min_elevation_deg, double max_elevation_deg, Rng& rng);

}  // namespace mrf3d

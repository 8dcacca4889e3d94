#include "mrf3d/sensor/icp.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/geometry/validate.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Normal equations of the linearised point-to-plane problem, summed over inlier pairs.
struct Equations {
  Matrix6d h = Matrix6d::Zero();  // Σ J Jᵀ
  Vector6d g = Vector6d::Zero();  // Σ J r
  double squared = 0;             // Σ r²
  Eigen::Index count = 0;         // inlier pairs

  void add(const Equations& o) {
    h += o.h;
    g += o.g;
    squared += o.squared;
    count += o.count;
  }
};

void check_inputs(const Points3f& source, const Points3f& target, const Points3f& normals,
                  const Eigen::Matrix4d& initial, const IcpOptions& o) {
  if (source.rows() == 0) throw Error("icp: the source point set is empty");
  if (target.rows() == 0) throw Error("icp: the target point set is empty");
  if (normals.rows() != target.rows())
    throw Error("icp: " + std::to_string(normals.rows()) + " target normals for " + std::to_string(target.rows()) +
                " target points");
  require_finite(source, "icp: source point");
  require_finite(target, "icp: target point");
  require_finite(normals, "icp: target normal");
  if (!initial.allFinite()) throw Error("icp: the initial transform is not finite");
  if (o.max_iterations < 0) throw Error("icp: max_iterations " + std::to_string(o.max_iterations) + " is negative");
  if (!(o.max_distance > 0) || !std::isfinite(o.max_distance))
    throw Error("icp: max_distance " + std::to_string(o.max_distance) + " must be positive and finite");
  if (!(o.translation_tolerance >= 0) || !(o.rotation_tolerance >= 0) || !(o.relative_rmse_tolerance >= 0))
    throw Error("icp: tolerances must be >= 0");
  if (o.source_stride < 1) throw Error("icp: source_stride " + std::to_string(o.source_stride) + " is less than 1");
}

}  // namespace

IcpResult icp_point_to_plane(const Points3f& source, const Points3f& target, const Points3f& target_normals,
                             const Eigen::Matrix4d& initial, const IcpOptions& options) {
  check_inputs(source, target, target_normals, initial, options);
  const KdTree3f tree(target);
  const Eigen::Index stride = options.source_stride;
  const Eigen::Index used = (source.rows() + stride - 1) / stride;
  const float max_distance = static_cast<float>(options.max_distance);

  // Rotations are linearised about the moving source centroid, which keeps the 6×6 system well conditioned when
  // the data lie far from the origin (e.g. 2 m in front of a camera).
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < source.rows(); i += stride) centroid += source.row(i).transpose().cast<double>();
  centroid /= static_cast<double>(used);

  // Pairs every used source point moved by `transform` with its nearest target point and sums the equations.
  auto linearise = [&](const Eigen::Matrix4d& transform) {
    const Eigen::Matrix3d rot = transform.topLeftCorner<3, 3>();
    const Eigen::Vector3d trans = transform.topRightCorner<3, 1>();
    const Eigen::Vector3d c = rot * centroid + trans;
    return tbb::parallel_deterministic_reduce(
        tbb::blocked_range<Eigen::Index>(0, used, 512), Equations{},
        [&](const tbb::blocked_range<Eigen::Index>& r, Equations eq) {
          for (Eigen::Index k = r.begin(); k != r.end(); ++k) {
            const Eigen::Vector3d p = rot * source.row(k * stride).transpose().cast<double>() + trans;
            const auto [j, d2] = tree.nearest(p.cast<float>(), max_distance);
            if (j < 0) continue;
            const Eigen::Vector3d q = target.row(j).transpose().cast<double>();
            const Eigen::Vector3d n = target_normals.row(j).transpose().cast<double>();
            const double res = (p - q).dot(n);
            Vector6d jac;
            jac << (p - c).cross(n), n;
            eq.h.selfadjointView<Eigen::Upper>().rankUpdate(jac);
            eq.g.noalias() += res * jac;
            eq.squared += res * res;
            ++eq.count;
          }
          return eq;
        },
        [](Equations a, const Equations& b) {
          a.add(b);
          return a;
        });
  };

  IcpResult result;  // the current pose and its quality
  result.transform = initial;
  IcpResult best;   // the lowest-RMSE pose seen since the inlier count last changed
  int stalled = 0;  // consecutive steps that did not improve on `best`
  bool small_step = false;
  while (true) {
    const Equations eq = linearise(result.transform);
    result.correspondences = static_cast<int>(eq.count);
    result.fitness = static_cast<double>(eq.count) / static_cast<double>(used);
    result.rmse = eq.count > 0 ? std::sqrt(eq.squared / static_cast<double>(eq.count)) : 0.0;
    if (eq.count == 0) break;  // no overlap: converged stays false
    if (result.iterations == 0 || result.correspondences != best.correspondences ||
        result.rmse < best.rmse * (1 - options.relative_rmse_tolerance)) {
      best = result;
      stalled = 0;
    } else if (options.relative_rmse_tolerance > 0 && ++stalled >= 2) {
      const int steps = result.iterations;
      result = best;
      result.iterations = steps;
      result.converged = true;
      break;
    }
    if (small_step) {
      result.converged = true;
      break;
    }
    if (result.iterations >= options.max_iterations) break;

    const Matrix6d h = eq.h.selfadjointView<Eigen::Upper>();
    const Vector6d x = h.ldlt().solve(-eq.g);  // LDLT zeroes directions the data do not constrain
    if (!x.allFinite()) break;
    const Eigen::Vector3d omega = x.head<3>();
    const Eigen::Vector3d delta_t = x.tail<3>();
    const double angle = omega.norm();
    const Eigen::Matrix3d step_rot =
        angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    // Step about the current source centroid c: p ↦ R_ω (p − c) + c + δt.
    const Eigen::Vector3d c =
        result.transform.topLeftCorner<3, 3>() * centroid + result.transform.topRightCorner<3, 1>();
    Eigen::Matrix4d step = Eigen::Matrix4d::Identity();
    step.topLeftCorner<3, 3>() = step_rot;
    step.topRightCorner<3, 1>() = c - step_rot * c + delta_t;
    result.transform = step * result.transform;
    // Re-orthonormalise the accumulated rotation so rounding cannot drift it off SO(3).
    const Eigen::Matrix3d rot = result.transform.topLeftCorner<3, 3>();
    result.transform.topLeftCorner<3, 3>() = Eigen::Quaterniond(rot).normalized().toRotationMatrix();
    ++result.iterations;
    small_step = delta_t.norm() < options.translation_tolerance && angle < options.rotation_tolerance;
  }
  return result;
}

}  // namespace mrf3d

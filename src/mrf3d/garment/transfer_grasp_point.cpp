#include "mrf3d/garment/transfer_grasp_point.h"

#include <Eigen/Geometry>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

Eigen::Vector3f surface_area_centroid(const TriangleMesh& mesh) {
  const Points3f& v = mesh.vertices();
  const Triangles3i& t = mesh.triangles();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double area = 0;
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d a = v.row(t(f, 0)).cast<double>(), b = v.row(t(f, 1)).cast<double>(),
                          c = v.row(t(f, 2)).cast<double>();
    const double A = 0.5 * (b - a).cross(c - a).norm();
    sum += A * (a + b + c) / 3.0;
    area += A;
  }
  if (!(area > 0)) throw Error("surface_area_centroid: the mesh has no area");
  return (sum / area).cast<float>();
}

GraspPointTransfer::GraspPointTransfer(const TriangleMesh& from, const TriangleMesh& to)
    : from_centre_(surface_area_centroid(from)), to_centre_(surface_area_centroid(to)) {
  const Eigen::Vector3f fmin = from.vertices().colwise().minCoeff(), fmax = from.vertices().colwise().maxCoeff();
  const Eigen::Vector3f tmin = to.vertices().colwise().minCoeff(), tmax = to.vertices().colwise().maxCoeff();
  from_low_ = from_centre_ - fmin;
  from_high_ = fmax - from_centre_;
  to_low_ = to_centre_ - tmin;
  to_high_ = tmax - to_centre_;
  to_tree_ = std::make_unique<KdTree3f>(to.vertices());
}

GraspPointTransfer::~GraspPointTransfer() = default;

Eigen::Vector3f GraspPointTransfer::map(const Eigen::Vector3f& p) const {
  Eigen::Vector3f q;
  for (int a = 0; a < 3; ++a) {
    const float d = p[a] - from_centre_[a];
    const float from_side = d >= 0 ? from_high_[a] : from_low_[a];
    const float to_side = d >= 0 ? to_high_[a] : to_low_[a];
    q[a] = to_centre_[a] + (from_side > 0 ? d / from_side * to_side : 0.0f);
  }
  return q;
}

int GraspPointTransfer::to_vertex(const Eigen::Vector3f& p) const { return to_tree_->nearest(map(p)).first; }

}  // namespace mrf3d

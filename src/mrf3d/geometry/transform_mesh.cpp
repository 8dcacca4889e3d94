#include "mrf3d/geometry/transform_mesh.h"

#include <Eigen/LU>

namespace mrf3d {

namespace {
Points3f transform_normals(const Points3f& normals, const Eigen::Matrix4d& transform) {
  const Eigen::Matrix3f n = transform.topLeftCorner<3, 3>().inverse().transpose().cast<float>();
  Points3f out = normals * n.transpose();
  out.rowwise().normalize();
  return out;
}
}  // namespace

Points3f transform_points(const Points3f& points, const Eigen::Matrix4d& transform) {
  const Eigen::Matrix3f r = transform.topLeftCorner<3, 3>().cast<float>();
  const Eigen::RowVector3f t = transform.topRightCorner<3, 1>().cast<float>().transpose();
  return (points * r.transpose()).rowwise() + t;
}

TriangleMesh transform_mesh(const TriangleMesh& mesh, const Eigen::Matrix4d& transform) {
  TriangleMesh out(transform_points(mesh.vertices(), transform), mesh.triangles());
  if (mesh.has_vertex_normals()) out.set_vertex_normals(transform_normals(mesh.vertex_normals(), transform));
  if (mesh.has_vertex_colors()) out.set_vertex_colors(mesh.vertex_colors());
  return out;
}

PointCloud transform_point_cloud(const PointCloud& cloud, const Eigen::Matrix4d& transform) {
  PointCloud out(transform_points(cloud.points(), transform));
  if (cloud.has_normals()) out.set_normals(transform_normals(cloud.normals(), transform));
  if (cloud.has_colors()) out.set_colors(cloud.colors());
  return out;
}

}  // namespace mrf3d

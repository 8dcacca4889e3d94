#pragma once
// Applies a 4×4 affine transform (rigid or similarity) to a mesh's vertices; normals are rotated and renormalised,
// colours kept.
#include <Eigen/Core>

#include "mrf3d/geometry/point_cloud.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

TriangleMesh transform_mesh(const TriangleMesh& mesh, const Eigen::Matrix4d& transform);
PointCloud transform_point_cloud(const PointCloud& cloud, const Eigen::Matrix4d& transform);
Points3f transform_points(const Points3f& points, const Eigen::Matrix4d& transform);

}  // namespace mrf3d

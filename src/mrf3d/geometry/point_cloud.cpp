#include "mrf3d/geometry/point_cloud.h"

#include "mrf3d/geometry/validate.h"

namespace mrf3d {

PointCloud::PointCloud(Points3f points) : points_(std::move(points)) { require_finite(points_, "point"); }

void PointCloud::set_normals(Points3f normals) {
  require_rows(normals.rows(), size(), "normals");
  normals_ = std::move(normals);
}

void PointCloud::set_colors(Colors3u8 colors) {
  require_rows(colors.rows(), size(), "colours");
  colors_ = std::move(colors);
}

}  // namespace mrf3d

#pragma once
// PointCloud: points with optional per-point normals and colours. Invariants (checked on construction): finite
// coordinates; attributes are either empty or one row per point.
#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

class PointCloud {
 public:
  PointCloud() = default;
  // Throws mrf3d::Error if a coordinate is not finite.
  explicit PointCloud(Points3f points);

  const Points3f& points() const noexcept { return points_; }
  const Points3f& normals() const noexcept { return normals_; }
  const Colors3u8& colors() const noexcept { return colors_; }
  bool has_normals() const noexcept { return normals_.rows() > 0; }
  bool has_colors() const noexcept { return colors_.rows() > 0; }

  // Attribute setters; throw mrf3d::Error unless the row count equals size() (or is 0, to clear).
  void set_normals(Points3f normals);
  void set_colors(Colors3u8 colors);

  Eigen::Index size() const noexcept { return points_.rows(); }
  bool empty() const noexcept { return points_.rows() == 0; }

 private:
  Points3f points_;   // N×3 positions
  Points3f normals_;  // N×3 unit normals, or 0 rows
  Colors3u8 colors_;  // N×3 RGB, or 0 rows
};

}  // namespace mrf3d

#pragma once
// Transfer of a point from one garment's rest mesh to another's, for recognising unseen garments (seed §4.5.4): a
// t-shirt held by some point is recognised against a sweater's database, and its true grasp point must be found on
// the sweater to score the prediction.
//
// The correspondence keeps the mirror-plane frame of compute_grasp_points: both meshes are centred on their area
// centroids (the planes x = c.x, z = c.z, and y = c.y), and along each axis, on each side of the centre, the point's
// offset is divided by that side's bounding-box extent of its mesh and multiplied by the other mesh's. The mapped
// point's nearest vertex of the other mesh is the transferred grasp point. A point of the kept quarter (x, z at or
// above the planes) stays in the kept quarter. This is a crude correspondence for garments of one kind whose parts
// line up along the axes (the torsos and sleeves of two tops, the legs of two pants), not a registration; the seed
// shows its unseen-garment results only as pictures.
#include <Eigen/Core>
#include <memory>

#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

class KdTree3f;

class GraspPointTransfer {
 public:
  // from, to: rest meshes (same units, y up, as compute_grasp_points assumes); `to` must outlive this object.
  // Throws mrf3d::Error if either has no triangle of positive area.
  GraspPointTransfer(const TriangleMesh& from, const TriangleMesh& to);
  ~GraspPointTransfer();
  GraspPointTransfer(const GraspPointTransfer&) = delete;
  GraspPointTransfer& operator=(const GraspPointTransfer&) = delete;

  // The point p of `from`'s frame mapped into `to`'s frame (per axis and side, see above).
  Eigen::Vector3f map(const Eigen::Vector3f& p) const;
  // The vertex of `to` nearest to map(p).
  int to_vertex(const Eigen::Vector3f& p) const;

 private:
  Eigen::Vector3f from_centre_, to_centre_;  // area centroids
  Eigen::Vector3f from_low_, from_high_;     // from: centre − bbox min, bbox max − centre (per axis)
  Eigen::Vector3f to_low_, to_high_;         // the same for `to`
  std::unique_ptr<KdTree3f> to_tree_;        // over to's vertices
};

// Area-weighted centroid of a mesh's surface. Throws mrf3d::Error if the mesh has no area.
Eigen::Vector3f surface_area_centroid(const TriangleMesh& mesh);

}  // namespace mrf3d

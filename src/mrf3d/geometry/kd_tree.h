#pragma once
// KdTree3f: nearest-neighbour queries over a fixed Points3f (nanoflann underneath). The points must outlive the tree.
#include <Eigen/Core>
#include <memory>
#include <utility>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"

namespace mrf3d {

class KdTree3f {
 public:
  // Builds the tree (leaf size 12); throws mrf3d::Error if points is empty, has more than INT_MAX rows or holds a
  // non-finite coordinate. All queries are const and may run concurrently from several threads.
  explicit KdTree3f(const Points3f& points);
  explicit KdTree3f(Points3f&&) = delete;  // the tree keeps a reference: a temporary would dangle
  ~KdTree3f();
  KdTree3f(const KdTree3f&) = delete;
  KdTree3f& operator=(const KdTree3f&) = delete;

  // Index of the nearest point and its squared distance.
  std::pair<int, float> nearest(const Eigen::Vector3f& query) const;
  // The nearest point closer than `max_distance`, or (-1, +inf) if there is none; prunes the search, so it is
  // much faster than nearest() for queries far from every point (ICP correspondence search).
  std::pair<int, float> nearest(const Eigen::Vector3f& query, float max_distance) const;
  // The k nearest (fewer if the tree is smaller), sorted by distance; returns their count.
  int knn(const Eigen::Vector3f& query, int k, int* indices, float* squared_distances) const;
  // All points closer than `radius`, as (index, squared distance), sorted by distance.
  std::vector<std::pair<int, float>> radius_search(const Eigen::Vector3f& query, float radius) const;

  const Points3f& points() const noexcept { return points_; }

 private:
  struct Impl;
  const Points3f& points_;      // indexed points (not owned)
  std::unique_ptr<Impl> impl_;  // nanoflann index
};

}  // namespace mrf3d

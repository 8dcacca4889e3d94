#include "mrf3d/geometry/kd_tree.h"

#include <algorithm>
#include <bit>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nanoflann.hpp>
#include <string>

#include "mrf3d/geometry/validate.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

// nanoflann dataset adaptor over the flat xyzxyz… storage of a row-major Points3f.
struct PointsAdaptor {
  const float* xyz;   // first coordinate of row 0
  std::size_t count;  // rows

  std::size_t kdtree_get_point_count() const { return count; }
  float kdtree_get_pt(std::uint32_t index, std::size_t dim) const { return xyz[3 * std::size_t{index} + dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointsAdaptor, float>,
                                                  PointsAdaptor, 3, std::uint32_t>;

// Keeps only the single nearest point closer than an initial bound.
class NearestResultSet {
 public:
  explicit NearestResultSet(float max_squared_distance) : best_(max_squared_distance) {}
  bool full() const { return true; }
  bool addPoint(float squared_distance, std::uint32_t index) {
    if (squared_distance < best_) {
      best_ = squared_distance;
      index_ = static_cast<int>(index);
    }
    return true;
  }
  float worstDist() const { return best_; }
  int index() const { return index_; }

 private:
  float best_;      // squared distance of the best point so far (or the bound)
  int index_ = -1;  // best point so far, -1 if none
};

const nanoflann::SearchParams kSearch(32, 0.0f, true);

// Sorts (distance bits << 32 | index) keys whose distances lie in [0, max_distance]. Large sets (spin-image supports
// of thousands of points) by a counting sort on the distance quantised into about n/2 buckets — quantising is
// monotone, so the buckets follow the key order; points on a surface spread evenly over squared distance, so each
// holds a few keys — then an insertion sort per bucket. The result is std::sort's.
void sort_distance_keys(std::vector<std::uint64_t>& keys, float max_distance, std::vector<std::uint64_t>& scratch) {
  const std::size_t n = keys.size();
  if (n < 64 || !(max_distance > 0) || !std::isfinite(max_distance)) {
    std::sort(keys.begin(), keys.end());
    return;
  }
  const std::size_t buckets = n / 2;
  const float scale = static_cast<float>(buckets) / max_distance;
  auto bucket = [&](std::uint64_t k) {
    const float d = std::bit_cast<float>(static_cast<std::uint32_t>(k >> 32)) * scale;
    return d >= static_cast<float>(buckets - 1) ? buckets - 1 : static_cast<std::size_t>(d);
  };
  thread_local std::vector<std::uint32_t> start;
  start.assign(buckets + 1, 0);
  for (const std::uint64_t k : keys) ++start[bucket(k) + 1];
  for (std::size_t b = 0; b < buckets; ++b) start[b + 1] += start[b];
  scratch.resize(n);
  for (const std::uint64_t k : keys) scratch[start[bucket(k)]++] = k;
  // start[b] is now the end of bucket b: insertion sort within each.
  std::size_t begin = 0;
  for (std::size_t b = 0; b < buckets; ++b) {
    const std::size_t end = start[b];
    for (std::size_t i = begin + 1; i < end; ++i) {
      const std::uint64_t k = scratch[i];
      std::size_t j = i;
      for (; j > begin && scratch[j - 1] > k; --j) scratch[j] = scratch[j - 1];
      scratch[j] = k;
    }
    begin = end;
  }
  keys.swap(scratch);
}

}  // namespace

struct KdTree3f::Impl {
  explicit Impl(const Points3f& points)
      : adaptor{points.data(), static_cast<std::size_t>(points.rows())},
        index(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {}
  PointsAdaptor adaptor;  // must be constructed before (and outlive) index
  Index index;            // the tree
};

KdTree3f::KdTree3f(const Points3f& points) : points_(points) {
  if (points.rows() == 0) throw Error("kd-tree: the point set is empty");
  if (points.rows() > INT_MAX)
    throw Error("kd-tree: " + std::to_string(points.rows()) + " points is more than the supported " +
                std::to_string(INT_MAX));
  require_finite(points, "kd-tree: point");
  impl_ = std::make_unique<Impl>(points);
}

KdTree3f::~KdTree3f() = default;

std::pair<int, float> KdTree3f::nearest(const Eigen::Vector3f& query) const {
  NearestResultSet result(std::numeric_limits<float>::infinity());
  impl_->index.findNeighbors(result, query.data(), kSearch);
  return {result.index(), result.worstDist()};
}

std::pair<int, float> KdTree3f::nearest(const Eigen::Vector3f& query, float max_distance) const {
  if (!(max_distance > 0)) return {-1, std::numeric_limits<float>::infinity()};
  NearestResultSet result(max_distance * max_distance);
  impl_->index.findNeighbors(result, query.data(), kSearch);
  if (result.index() < 0) return {-1, std::numeric_limits<float>::infinity()};
  return {result.index(), result.worstDist()};
}

int KdTree3f::knn(const Eigen::Vector3f& query, int k, int* indices, float* squared_distances) const {
  if (k <= 0) return 0;
  nanoflann::KNNResultSet<float, int, std::size_t> result(static_cast<std::size_t>(k));
  result.init(indices, squared_distances);
  impl_->index.findNeighbors(result, query.data(), kSearch);
  return static_cast<int>(result.size());
}

std::vector<std::pair<int, float>> KdTree3f::radius_search(const Eigen::Vector3f& query, float radius) const {
  std::vector<std::pair<int, float>> out;
  if (!(radius > 0)) return out;
  nanoflann::RadiusResultSet<float, int> result(radius * radius, out);
  impl_->index.findNeighbors(result, query.data(), kSearch);
  // Order by (distance, index), a total order, by sorting 64-bit keys (a non-negative float's bits order like
  // its value) — the same result as comparing the pairs, at less cost.
  thread_local std::vector<std::uint64_t> keys, scratch;
  keys.resize(out.size());
  for (std::size_t i = 0; i < out.size(); ++i)
    keys[i] = static_cast<std::uint64_t>(out[i].second > 0.0f ? std::bit_cast<std::uint32_t>(out[i].second) : 0u)
                  << 32 |
              static_cast<std::uint32_t>(out[i].first);
  sort_distance_keys(keys, radius * radius, scratch);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = {static_cast<int>(keys[i] & 0xFFFFFFFFu), std::bit_cast<float>(static_cast<std::uint32_t>(keys[i] >> 32))};
  return out;
}

}  // namespace mrf3d

#include "mrf3d/garment/depth_view_index.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

DepthViewIndex::DepthViewIndex(int dim, DepthViewMetric metric) : dim_(dim), metric_(metric) {
  if (dim < 1) throw Error("depth view index: dim must be at least 1, got " + std::to_string(dim));
  if (metric != DepthViewMetric::l2 && metric != DepthViewMetric::l1) throw Error("depth view index: unknown metric");
}

void DepthViewIndex::add(std::span<const float> descriptors, std::span<const std::int64_t> ids) {
  if (descriptors.size() != ids.size() * static_cast<std::size_t>(dim_))
    throw Error("depth view index: add got " + std::to_string(descriptors.size()) + " floats for " +
                std::to_string(ids.size()) + " ids of dim " + std::to_string(dim_));
  for (std::size_t i = 0; i < descriptors.size(); ++i)
    if (!std::isfinite(descriptors[i]))
      throw Error("depth view index: descriptor " + std::to_string(i / static_cast<std::size_t>(dim_)) +
                  " has a non-finite value");
  data_.insert(data_.end(), descriptors.begin(), descriptors.end());
  ids_.insert(ids_.end(), ids.begin(), ids.end());
}

void DepthViewIndex::search(std::span<const float> queries, int k, std::span<float> distances,
                            std::span<std::int64_t> labels) const {
  if (k < 1) throw Error("depth view index: k must be at least 1");
  if (queries.size() % static_cast<std::size_t>(dim_) != 0)
    throw Error("depth view index: queries hold " + std::to_string(queries.size()) + " floats, not a multiple of dim " +
                std::to_string(dim_));
  const std::size_t nq = queries.size() / static_cast<std::size_t>(dim_), kk = static_cast<std::size_t>(k);
  if (distances.size() != nq * kk || labels.size() != nq * kk)
    throw Error("depth view index: outputs need nq × k = " + std::to_string(nq * kk) + " values");
  const std::size_t n = ids_.size(), d = static_cast<std::size_t>(dim_);
  using Vec = Eigen::Map<const Eigen::VectorXf>;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nq), [&](const tbb::blocked_range<std::size_t>& r) {
    std::vector<float> dist(n);
    std::vector<std::size_t> order(n);
    for (std::size_t q = r.begin(); q != r.end(); ++q) {
      const Vec query(queries.data() + q * d, dim_);
      for (std::size_t i = 0; i < n; ++i) {
        const Vec a(data_.data() + i * d, dim_);
        dist[i] = metric_ == DepthViewMetric::l2 ? (a - query).squaredNorm() : (a - query).cwiseAbs().sum();
      }
      const std::size_t m = std::min(kk, n);
      std::iota(order.begin(), order.end(), std::size_t{0});
      std::partial_sort(
          order.begin(), order.begin() + static_cast<std::ptrdiff_t>(m), order.end(),
          [&](std::size_t x, std::size_t y) { return dist[x] < dist[y] || (dist[x] == dist[y] && x < y); });
      for (std::size_t j = 0; j < kk; ++j) {
        const std::size_t o = q * kk + j;
        if (j < m) {
          distances[o] = dist[order[j]];
          labels[o] = ids_[order[j]];
        } else {
          distances[o] = std::numeric_limits<float>::infinity();
          labels[o] = -1;
        }
      }
    }
  });
}

void DepthViewIndex::reset() {
  data_.clear();
  ids_.clear();
}

void DepthViewIndex::save(const std::filesystem::path& path) const {
  BinaryWriter out;
  out.write_pod<std::int32_t>(dim_);
  out.write_pod<std::int32_t>(static_cast<std::int32_t>(metric_));
  out.write_pod<std::uint64_t>(static_cast<std::uint64_t>(ntotal()));
  out.write_vector<float>(data_);
  out.write_vector<std::int64_t>(ids_);
  out.write_string(metadata);
  write_binary_file(path, kFormat, kVersion, out);
}

DepthViewIndex DepthViewIndex::load(const std::filesystem::path& path) {
  BinaryReader in = read_binary_file(path, kFormat, kVersion);
  const std::int32_t dim = in.read_pod<std::int32_t>();
  const std::int32_t metric = in.read_pod<std::int32_t>();
  if (dim < 1) in.fail("dim", "must be at least 1, got " + std::to_string(dim));
  if (metric != 0 && metric != 1) in.fail("metric", "unknown metric " + std::to_string(metric));
  DepthViewIndex index(dim, static_cast<DepthViewMetric>(metric));
  const std::uint64_t n = in.read_pod<std::uint64_t>();
  if (n > (in.remaining() / 4) / static_cast<std::uint64_t>(dim))
    in.fail("ntotal", std::to_string(n) + " descriptors cannot fit in the file");
  index.data_ = in.read_vector<float>(static_cast<std::int64_t>(n * static_cast<std::uint64_t>(dim)), "descriptors");
  index.ids_ = in.read_vector<std::int64_t>(static_cast<std::int64_t>(n), "ids");
  for (float v : index.data_)
    if (!std::isfinite(v)) in.fail("descriptors", "a non-finite value");
  index.metadata = in.read_string();
  in.expect_end();
  return index;
}

}  // namespace mrf3d

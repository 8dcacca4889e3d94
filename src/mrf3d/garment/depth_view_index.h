#pragma once
// DepthViewIndex: a flat (brute-force) nearest-neighbour index of depth view descriptors (the classifier of the
// Li et al. 2014 baseline), FAISS style: add descriptors with ids, search the k nearest for a batch of queries,
// reset, save / load. Descriptors are stored in one flat float array (ntotal × dim).
//
// Search: L2 (squared Euclidean) or L1 distance to every stored descriptor (Eigen-vectorised), results sorted by
// distance, ties by insertion order; parallel over the queries, deterministic.
//
// File format "mrf3d.depth-view-index" version 1 (util/binary_file.h container, CRC-32): dim (i32), metric (i32),
// ntotal (u64), descriptors (f32 array), ids (i64 array), metadata (string).
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace mrf3d {

enum class DepthViewMetric {
  l2 = 0,  // squared Euclidean distance
  l1 = 1,  // sum of absolute differences
};

class DepthViewIndex {
 public:
  // dim ≥ 1: descriptor length. Throws mrf3d::Error otherwise.
  explicit DepthViewIndex(int dim, DepthViewMetric metric = DepthViewMetric::l2);

  // Appends n = ids.size() descriptors (descriptors: n × dim floats, finite). Throws mrf3d::Error on a size
  // mismatch or a non-finite value.
  void add(std::span<const float> descriptors, std::span<const std::int64_t> ids);

  // Inputs: queries (nq × dim floats), k ≥ 1. Outputs (nq × k each, row-major; padded with distance +inf and
  // label −1 when k > ntotal): distances, labels (the ids given to add). Throws mrf3d::Error on a size mismatch.
  void search(std::span<const float> queries, int k, std::span<float> distances, std::span<std::int64_t> labels) const;

  void reset();  // removes every descriptor (keeps dim, metric and metadata)

  // Writes the index atomically. Throws mrf3d::Error if it cannot be written.
  void save(const std::filesystem::path& path) const;
  // Reads an index. Throws mrf3d::InputError naming the file on a wrong format or version, a bad checksum, a
  // truncated file or inconsistent sizes.
  static DepthViewIndex load(const std::filesystem::path& path);

  std::int64_t ntotal() const noexcept { return static_cast<std::int64_t>(ids_.size()); }
  int dim() const noexcept { return dim_; }
  DepthViewMetric metric() const noexcept { return metric_; }
  const std::vector<float>& descriptors() const noexcept { return data_; }
  const std::vector<std::int64_t>& ids() const noexcept { return ids_; }
  std::string metadata;  // free-form description of how the descriptors were made (saved with the index)

  static constexpr const char* kFormat = "mrf3d.depth-view-index";  // container format name
  static constexpr std::uint32_t kVersion = 1;                      // container version

 private:
  int dim_;                        // descriptor length
  DepthViewMetric metric_;         // distance
  std::vector<float> data_;        // ntotal × dim, flat
  std::vector<std::int64_t> ids_;  // one per descriptor
};

}  // namespace mrf3d

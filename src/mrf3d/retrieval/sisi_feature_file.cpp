#include "mrf3d/retrieval/sisi_feature_file.h"

#include <cstdint>
#include <string>

#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
constexpr const char* kFormat = "mrf3d.sisi-features";
constexpr std::uint32_t kVersion = 1;

template <class Matrix>
void write_matrix(BinaryWriter& w, const Matrix& m) {
  w.write_pod<std::int64_t>(m.rows());
  w.write_pod<std::int64_t>(m.cols());
  w.write_vector<typename Matrix::Scalar>({m.data(), static_cast<std::size_t>(m.size())});
}

template <class Matrix>
void read_matrix(BinaryReader& r, Matrix& m, const char* what, Eigen::Index expected_cols = -1) {
  const auto rows = r.read_pod<std::int64_t>(), cols = r.read_pod<std::int64_t>();
  if (rows < 0 || cols < 0 || (expected_cols >= 0 && cols != expected_cols) ||
      (rows > 0 && cols > 0 && static_cast<std::uint64_t>(rows) > r.remaining() / static_cast<std::uint64_t>(cols)))
    r.fail(std::string("payload byte ") + std::to_string(r.position()),
           std::string(what) + ": bad shape " + std::to_string(rows) + " x " + std::to_string(cols));
  m.resize(rows, cols);
  r.read_array(m.data(), static_cast<std::size_t>(m.size()), what);
}
}  // namespace

void write_sisi_features(const std::filesystem::path& path, const SisiFeatures& f) {
  BinaryWriter w;
  write_matrix(w, f.positions);
  write_matrix(w, f.normals);
  w.write_vector<float>(f.scales);
  w.write_vector<float>(f.responses);
  w.write_vector<int>(f.levels);
  write_matrix(w, f.descriptors);
  w.write_pod<float>(f.spacing);
  w.write_pod<std::int32_t>(f.samples);
  write_matrix(w, f.dense_positions);
  w.write_vector<float>(f.dense_scales);
  write_matrix(w, f.dense_descriptors);
  write_binary_file(path, kFormat, kVersion, w);
}

SisiFeatures read_sisi_features(const std::filesystem::path& path) {
  BinaryReader r = read_binary_file(path, kFormat, kVersion);
  SisiFeatures f;
  read_matrix(r, f.positions, "positions", 3);
  const auto n = static_cast<std::int64_t>(f.positions.rows());
  read_matrix(r, f.normals, "normals", 3);
  f.scales = r.read_vector<float>(n, "scales");
  f.responses = r.read_vector<float>(n, "responses");
  f.levels = r.read_vector<int>(n, "levels");
  read_matrix(r, f.descriptors, "descriptors");
  f.spacing = r.read_pod<float>();
  f.samples = r.read_pod<std::int32_t>();
  read_matrix(r, f.dense_positions, "dense positions", 3);
  f.dense_scales = r.read_vector<float>(static_cast<std::int64_t>(f.dense_positions.rows()), "dense scales");
  read_matrix(r, f.dense_descriptors, "dense descriptors");
  r.expect_end();
  if (f.normals.rows() != n || f.descriptors.rows() != n)
    r.fail("", std::to_string(n) + " keypoints but " + std::to_string(f.normals.rows()) + " normals and " +
                   std::to_string(f.descriptors.rows()) + " descriptors");
  if (f.dense_descriptors.rows() != f.dense_positions.rows() ||
      (f.dense_descriptors.rows() > 0 && f.dense_descriptors.cols() != f.descriptors.cols()))
    r.fail("", "dense descriptors do not match the dense positions or the descriptor dimension");
  return f;
}

}  // namespace mrf3d

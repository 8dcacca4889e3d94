#pragma once
// Synthetic classification data and small helpers shared by the core tests.
#include <Eigen/Dense>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <random>
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/random.h"

namespace mrf3d::test {

struct Dataset {
  RowMatrixXf x;                     // samples
  std::vector<std::int32_t> labels;  // class per row
};

inline bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

inline Eigen::VectorXf gaussian_vector(int d, Rng& rng) {
  std::normal_distribution<float> g(0.0f, 1.0f);
  Eigen::VectorXf v(d);
  for (int j = 0; j < d; ++j) v[j] = g(rng);
  return v;
}

// n points ~ N(0, I) in d dims labelled by the side of a fixed hyperplane (w·x + b >= 0), points closer than
// `margin` to the hyperplane dropped and redrawn.
inline Dataset hyperplane_data(int n, int d, const Eigen::VectorXf& w, float b, float margin, Rng& rng) {
  Dataset data{RowMatrixXf(n, d), std::vector<std::int32_t>(static_cast<std::size_t>(n))};
  for (int i = 0; i < n;) {
    const Eigen::VectorXf x = gaussian_vector(d, rng);
    const float s = w.dot(x) + b;
    if (std::abs(s) < margin) continue;
    data.x.row(i) = x.transpose();
    data.labels[static_cast<std::size_t>(i)] = s >= 0.0f ? 1 : 0;
    ++i;
  }
  return data;
}

// n points per class from isotropic Gaussians N(means.row(k), I).
inline Dataset gaussian_classes(const RowMatrixXf& means, int n_per_class, Rng& rng) {
  const int k = static_cast<int>(means.rows()), d = static_cast<int>(means.cols());
  Dataset data{RowMatrixXf(k * n_per_class, d), std::vector<std::int32_t>(static_cast<std::size_t>(k * n_per_class))};
  for (int c = 0; c < k; ++c)
    for (int i = 0; i < n_per_class; ++i) {
      const int r = c * n_per_class + i;
      data.x.row(r) = means.row(c) + gaussian_vector(d, rng).transpose();
      data.labels[static_cast<std::size_t>(r)] = c;
    }
  return data;
}

template <class Pred>
double accuracy(const std::vector<std::int32_t>& truth, const Pred& predicted) {
  std::size_t ok = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) ok += truth[i] == predicted[i];
  return static_cast<double>(ok) / static_cast<double>(truth.size());
}

inline std::vector<std::uint8_t> file_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
inline void write_bytes(const std::filesystem::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace mrf3d::test

#pragma once
// Flat, row-major Eigen matrices used across mrf3d: N×3 float rows are xyzxyz… in memory, so they can be handed
// to Embree, nanoflann or SIMD loops without copies.
#include <Eigen/Core>
#include <cstdint>

namespace mrf3d {

using Points3f = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;            // N×3 positions or normals
using Triangles3i = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;  // M×3 vertex indices
using Colors3u8 = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;    // N×3 RGB, 0–255

}  // namespace mrf3d

#include "mrf3d/io/detail/format_ply.h"

#include <bit>
#include <cstring>

#include "mrf3d/io/detail/scan_text.h"

namespace mrf3d::io_detail {
namespace {
template <class T>
void append_le(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if constexpr (std::endian::native == std::endian::big)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  out.append(b, sizeof(T));
}
}  // namespace

std::string format_ply(const Points3f& vertices, const Points3f& normals, const Colors3u8& colors,
                       const Triangles3i* triangles, bool ascii) {
  const Eigen::Index n = vertices.rows();
  const bool has_n = normals.rows() == n && n > 0;
  const bool has_c = colors.rows() == n && n > 0;
  std::string out = "ply\nformat ";
  out += ascii ? "ascii 1.0\n" : "binary_little_endian 1.0\n";
  out += "comment written by mrf3d\nelement vertex " + std::to_string(n) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (has_n) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (has_c) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (triangles)
    out += "element face " + std::to_string(triangles->rows()) + "\nproperty list uchar int vertex_indices\n";
  out += "end_header\n";
  const std::size_t nt = triangles ? static_cast<std::size_t>(triangles->rows()) : 0;
  if (ascii) {
    out.reserve(out.size() + static_cast<std::size_t>(n) * (has_n ? 72 : 36) + nt * 24);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        if (k) out += ' ';
        append_number(out, vertices(i, k));
      }
      if (has_n)
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          append_number(out, normals(i, k));
        }
      if (has_c)
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          append_number(out, static_cast<int>(colors(i, k)));
        }
      out += '\n';
    }
    for (std::size_t t = 0; t < nt; ++t) {
      out += '3';
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, (*triangles)(static_cast<Eigen::Index>(t), k));
      }
      out += '\n';
    }
  } else {
    out.reserve(out.size() + static_cast<std::size_t>(n) * (12 + (has_n ? 12 : 0) + (has_c ? 3 : 0)) + nt * 13);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) append_le(out, vertices(i, k));
      if (has_n)
        for (int k = 0; k < 3; ++k) append_le(out, normals(i, k));
      if (has_c)
        for (int k = 0; k < 3; ++k) out += static_cast<char>(colors(i, k));
    }
    for (std::size_t t = 0; t < nt; ++t) {
      out += static_cast<char>(3);
      for (int k = 0; k < 3; ++k) append_le(out, (*triangles)(static_cast<Eigen::Index>(t), k));
    }
  }
  return out;
}

}  // namespace mrf3d::io_detail

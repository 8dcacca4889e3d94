#include "mrf3d/io/write_triangle_mesh.h"

#include <Eigen/Geometry>
#include <bit>
#include <cmath>
#include <cstring>
#include <string>

#include "mrf3d/io/detail/format_ply.h"
#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using namespace io_detail;

std::string format_obj(const TriangleMesh& m) {
  const Eigen::Index n = m.num_vertices();
  const bool has_n = m.has_vertex_normals(), has_c = m.has_vertex_colors();
  std::string out = "# written by mrf3d\n";
  out.reserve(static_cast<std::size_t>(n) * (has_n ? 80 : 40) + static_cast<std::size_t>(m.num_triangles()) * 30);
  for (Eigen::Index i = 0; i < n; ++i) {
    out += 'v';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      append_number(out, m.vertices()(i, k));
    }
    if (has_c)  // the common "v x y z r g b" extension, colour in [0,1]
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, static_cast<float>(m.vertex_colors()(i, k)) / 255.0f);
      }
    out += '\n';
  }
  if (has_n)
    for (Eigen::Index i = 0; i < n; ++i) {
      out += "vn";
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, m.vertex_normals()(i, k));
      }
      out += '\n';
    }
  for (Eigen::Index t = 0; t < m.num_triangles(); ++t) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      const std::int32_t idx = m.triangles()(t, k) + 1;
      append_number(out, idx);
      if (has_n) {
        out += "//";
        append_number(out, idx);
      }
    }
    out += '\n';
  }
  return out;
}

std::string format_off(const TriangleMesh& m) {
  const bool has_n = m.has_vertex_normals(), has_c = m.has_vertex_colors();
  std::string out = std::string(has_c ? "C" : "") + (has_n ? "N" : "") + "OFF\n";
  out += std::to_string(m.num_vertices()) + " " + std::to_string(m.num_triangles()) + " 0\n";
  for (Eigen::Index i = 0; i < m.num_vertices(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (k) out += ' ';
      append_number(out, m.vertices()(i, k));
    }
    if (has_n)
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, m.vertex_normals()(i, k));
      }
    if (has_c) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        append_number(out, static_cast<int>(m.vertex_colors()(i, k)));
      }
      out += " 255";
    }
    out += '\n';
  }
  for (Eigen::Index t = 0; t < m.num_triangles(); ++t) {
    out += '3';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      append_number(out, m.triangles()(t, k));
    }
    out += '\n';
  }
  return out;
}

template <class T>
void put_le(char* p, T v) {
  std::memcpy(p, &v, sizeof(T));
  if constexpr (std::endian::native == std::endian::big)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(p[i], p[sizeof(T) - 1 - i]);
}

std::string format_stl(const TriangleMesh& m) {
  const Eigen::Index nt = m.num_triangles();
  if (nt > 0xFFFFFFFFll) throw Error("STL holds at most 2^32-1 triangles");
  std::string out(84 + static_cast<std::size_t>(nt) * 50, '\0');
  const char header[] = "binary STL written by mrf3d";
  std::memset(out.data(), ' ', 80);
  std::memcpy(out.data(), header, sizeof(header) - 1);
  put_le(out.data() + 80, static_cast<std::uint32_t>(nt));
  for (Eigen::Index t = 0; t < nt; ++t) {
    char* p = out.data() + 84 + static_cast<std::size_t>(t) * 50;
    const Eigen::Vector3f a = m.vertices().row(m.triangles()(t, 0)).transpose();
    const Eigen::Vector3f b = m.vertices().row(m.triangles()(t, 1)).transpose();
    const Eigen::Vector3f c = m.vertices().row(m.triangles()(t, 2)).transpose();
    Eigen::Vector3f nrm = (b - a).cross(c - a);
    const float len = nrm.norm();
    nrm = len > 0 && std::isfinite(len) ? Eigen::Vector3f(nrm / len) : Eigen::Vector3f::Zero();
    const Eigen::Vector3f* v[4] = {&nrm, &a, &b, &c};
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 3; ++k) put_le(p + r * 12 + k * 4, (*v[r])(k));
  }
  return out;
}

}  // namespace

void write_triangle_mesh(const std::filesystem::path& path, const TriangleMesh& mesh, bool ascii) {
  const std::string ext = lower_extension(path);
  std::string bytes;
  if (ext == "ply")
    bytes = format_ply(mesh.vertices(), mesh.vertex_normals(), mesh.vertex_colors(), &mesh.triangles(), ascii);
  else if (ext == "obj")
    bytes = format_obj(mesh);
  else if (ext == "off")
    bytes = format_off(mesh);
  else if (ext == "stl")
    bytes = format_stl(mesh);
  else
    throw Error(path.string() + ": unknown mesh extension '." + ext + "' (expected .ply, .obj, .off or .stl)");
  write_file_bytes(path, bytes);
}

}  // namespace mrf3d

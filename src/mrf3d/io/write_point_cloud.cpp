#include "mrf3d/io/write_point_cloud.h"

#include <lzf.h>

#include <bit>
#include <cstring>
#include <string>
#include <vector>

#include "mrf3d/io/detail/format_ply.h"
#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using namespace io_detail;

template <class T>
void put_le(unsigned char* p, T v) {
  std::memcpy(p, &v, sizeof(T));
  if constexpr (std::endian::native == std::endian::big)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(p[i], p[sizeof(T) - 1 - i]);
}

std::uint32_t pack_rgb(const Colors3u8& c, Eigen::Index i) {
  return 0xFF000000u | (std::uint32_t{c(i, 0)} << 16) | (std::uint32_t{c(i, 1)} << 8) | std::uint32_t{c(i, 2)};
}

std::string format_pcd(const PointCloud& cloud, bool ascii, bool compressed, const std::filesystem::path& path) {
  const Eigen::Index n = cloud.size();
  const bool has_n = cloud.has_normals(), has_c = cloud.has_colors();
  const int nfields = 3 + (has_n ? 3 : 0) + (has_c ? 1 : 0);
  std::string out = "# .PCD v0.7 - Point Cloud Data file format (written by mrf3d)\nVERSION 0.7\nFIELDS x y z";
  if (has_n) out += " normal_x normal_y normal_z";
  if (has_c) out += " rgba";
  out += "\nSIZE";
  for (int f = 0; f < nfields; ++f) out += " 4";
  out += "\nTYPE F F F";
  if (has_n) out += " F F F";
  if (has_c) out += " U";
  out += "\nCOUNT";
  for (int f = 0; f < nfields; ++f) out += " 1";
  out += "\nWIDTH " + std::to_string(n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(n) + "\n";
  if (ascii) {
    out += "DATA ascii\n";
    for (Eigen::Index i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        if (k) out += ' ';
        append_number(out, cloud.points()(i, k));
      }
      if (has_n)
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          append_number(out, cloud.normals()(i, k));
        }
      if (has_c) {
        out += ' ';
        append_number(out, pack_rgb(cloud.colors(), i));
      }
      out += '\n';
    }
    return out;
  }
  const std::size_t point_size = static_cast<std::size_t>(nfields) * 4;
  const std::size_t total = point_size * static_cast<std::size_t>(n);
  if (total > 0xFFFFFFFFu) throw Error(path.string() + ": cloud too large for PCD (over 4 GiB)");
  std::vector<unsigned char> raw(total);
  // Field f of point i lives at i*point_size + 4f (binary) or f*4n + 4i (binary_compressed, structure of arrays).
  auto at = [&](Eigen::Index i, int f) {
    const std::size_t ui = static_cast<std::size_t>(i), uf = static_cast<std::size_t>(f);
    return raw.data() + (compressed ? uf * 4 * static_cast<std::size_t>(n) + ui * 4 : ui * point_size + uf * 4);
  };
  for (Eigen::Index i = 0; i < n; ++i) {
    int f = 0;
    for (int k = 0; k < 3; ++k) put_le(at(i, f++), cloud.points()(i, k));
    if (has_n)
      for (int k = 0; k < 3; ++k) put_le(at(i, f++), cloud.normals()(i, k));
    if (has_c) put_le(at(i, f++), pack_rgb(cloud.colors(), i));
  }
  if (!compressed) {
    out += "DATA binary\n";
    out.append(reinterpret_cast<const char*>(raw.data()), raw.size());
    return out;
  }
  out += "DATA binary_compressed\n";
  std::vector<unsigned char> packed(total + total / 16 + 64);
  const unsigned int csize = total == 0 ? 0
                                        : lzf_compress(raw.data(), static_cast<unsigned int>(total), packed.data(),
                                                       static_cast<unsigned int>(packed.size()));
  if (total > 0 && csize == 0) throw Error(path.string() + ": LZF compression failed");
  unsigned char sizes[8];
  put_le(sizes, static_cast<std::uint32_t>(csize));
  put_le(sizes + 4, static_cast<std::uint32_t>(total));
  out.append(reinterpret_cast<const char*>(sizes), 8);
  out.append(reinterpret_cast<const char*>(packed.data()), csize);
  return out;
}

}  // namespace

void write_point_cloud(const std::filesystem::path& path, const PointCloud& cloud, bool ascii, bool compressed) {
  const std::string ext = lower_extension(path);
  std::string bytes;
  if (ext == "ply")
    bytes = format_ply(cloud.points(), cloud.normals(), cloud.colors(), nullptr, ascii);
  else if (ext == "pcd")
    bytes = format_pcd(cloud, ascii, compressed && !ascii, path);
  else
    throw Error(path.string() + ": unknown point cloud extension '." + ext + "' (expected .ply or .pcd)");
  write_file_bytes(path, bytes);
}

}  // namespace mrf3d

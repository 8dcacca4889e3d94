#include "mrf3d/io/read_point_cloud.h"

#include <lzf.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "mrf3d/io/detail/parse_ply.h"
#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using namespace io_detail;

// Keeps the rows whose position is finite; throws if none is.
PointCloud finish_cloud(Points3f xyz, Points3f normals, Colors3u8 colors, const std::string& source) {
  const Eigen::Index n = xyz.rows();
  Eigen::Index kept = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const float* r = xyz.row(i).data();
    if (!(std::isfinite(r[0]) && std::isfinite(r[1]) && std::isfinite(r[2]))) continue;
    if (kept != i) {
      xyz.row(kept) = xyz.row(i);
      if (normals.rows()) normals.row(kept) = normals.row(i);
      if (colors.rows()) colors.row(kept) = colors.row(i);
    }
    ++kept;
  }
  if (kept == 0) throw InputError(source, "", n == 0 ? "no points" : "no point has finite coordinates");
  if (kept != n) {
    xyz.conservativeResize(kept, 3);
    if (normals.rows()) normals.conservativeResize(kept, 3);
    if (colors.rows()) colors.conservativeResize(kept, 3);
  }
  // A NaN normal (PCL writes them where it could not estimate one) becomes zero: "no normal".
  for (Eigen::Index i = 0; i < normals.rows(); ++i)
    if (!normals.row(i).allFinite()) normals.row(i).setZero();
  PointCloud c(std::move(xyz));
  if (normals.rows()) c.set_normals(std::move(normals));
  if (colors.rows()) c.set_colors(std::move(colors));
  return c;
}

PointCloud parse_ply_cloud(std::string_view bytes, const std::string& source) {
  PlyData d = parse_ply(bytes, source, /*read_faces=*/false, /*reject_nonfinite=*/false);
  return finish_cloud(std::move(d.vertices), std::move(d.normals), std::move(d.colors), source);
}

// ---- PCD ----
struct PcdField {
  std::string name;         // field name
  int size = 4;             // bytes per value
  char type = 'F';          // 'F', 'I' or 'U'
  std::uint64_t count = 1;  // values per point
  std::size_t offset = 0;   // byte offset within a point (binary) / first value index (ascii)
};

enum PcdSlot { kX, kY, kZ, kNx, kNy, kNz, kRgb, kSlots };

int pcd_slot(std::string_view n) {
  static constexpr std::string_view kNames[] = {"x", "y", "z", "normal_x", "normal_y", "normal_z"};
  for (int s = 0; s < 6; ++s)
    if (n == kNames[s]) return s;
  if (n == "rgb" || n == "rgba") return kRgb;
  return -1;
}

double decode_pcd(const unsigned char* p, const PcdField& f) {
  const bool swap = std::endian::native == std::endian::big;  // PCD binary data is little endian
  switch (f.type) {
    case 'F':
      return f.size == 4 ? static_cast<double>(load<float>(p, swap)) : load<double>(p, swap);
    case 'U':
      switch (f.size) {
        case 1:
          return p[0];
        case 2:
          return load<std::uint16_t>(p, swap);
        case 4:
          return load<std::uint32_t>(p, swap);
        default:
          return static_cast<double>(load<std::uint64_t>(p, swap));
      }
    default:
      switch (f.size) {
        case 1:
          return static_cast<std::int8_t>(p[0]);
        case 2:
          return load<std::int16_t>(p, swap);
        case 4:
          return load<std::int32_t>(p, swap);
        default:
          return static_cast<double>(load<std::int64_t>(p, swap));
      }
  }
}

void unpack_rgb(std::uint32_t v, std::uint8_t* c) {
  c[0] = static_cast<std::uint8_t>(v >> 16);
  c[1] = static_cast<std::uint8_t>(v >> 8);
  c[2] = static_cast<std::uint8_t>(v);
}

class PcdParser {
 public:
  explicit PcdParser(const std::string& source) : source_(source) {}

  PointCloud run(std::string_view bytes) {
    LineScanner lines(bytes);
    parse_header(lines);
    const std::string_view body = bytes.substr(lines.offset());
    const Eigen::Index n = static_cast<Eigen::Index>(points_);
    if (data_ == "ascii") {
      const std::uint64_t tokens = values_per_point();
      if (points_ > 0 && points_ > (body.size() + 1) / (2 * tokens)) truncated(lines.offset(), body.size());
      alloc(n);
      read_ascii(body, lines.line() + 1);
    } else if (data_ == "binary") {
      if (points_ > body.size() / point_size_) truncated(lines.offset(), body.size());
      alloc(n);
      read_binary(reinterpret_cast<const unsigned char*>(body.data()), false);
    } else {
      read_compressed(body, lines.offset(), n);
    }
    return finish_cloud(std::move(xyz_), std::move(normals_), std::move(colors_), source_);
  }

 private:
  [[noreturn]] void truncated(std::size_t at, std::size_t have) const {
    throw InputError(source_, byte_pos(at),
                     "header declares " + std::to_string(points_) + " points of " + std::to_string(point_size_) +
                         " bytes but only " + std::to_string(have) + " bytes of data follow");
  }

  std::uint64_t values_per_point() const {
    std::uint64_t t = 0;
    for (const PcdField& f : fields_) t += f.count;
    return t;
  }

  void alloc(Eigen::Index n) {
    xyz_.resize(n, 3);
    if (slot_[kNx] && slot_[kNy] && slot_[kNz]) normals_.resize(n, 3);
    if (slot_[kRgb]) colors_.resize(n, 3);
  }

  void parse_header(LineScanner& lines) {
    std::string_view line, kw, tok;
    bool have_width = false, have_points = false, have_fields = false;
    std::uint64_t width = 0, height = 1;
    std::vector<std::string_view> sizes, types, counts;
    for (;;) {
      if (!lines.next(line)) throw InputError(source_, "header", "no DATA line");
      LineTokens tk(line);
      if (!tk.next(kw) || kw.front() == '#') continue;
      const std::string pos = line_pos(lines.line());
      std::vector<std::string_view> args;
      while (tk.next(tok)) args.push_back(tok);
      auto one_count = [&](std::uint64_t& out) {
        if (args.size() != 1 || !parse_number(args[0], out))
          throw InputError(source_, pos, std::string(kw) + " needs one non-negative integer");
      };
      if (kw == "VERSION") {
        continue;
      } else if (kw == "FIELDS" || kw == "COLUMNS") {
        if (args.empty()) throw InputError(source_, pos, "FIELDS lists no fields");
        fields_.clear();
        for (std::string_view a : args) fields_.push_back(PcdField{std::string(a)});
        have_fields = true;
      } else if (kw == "SIZE") {
        sizes = args;
      } else if (kw == "TYPE") {
        types = args;
      } else if (kw == "COUNT") {
        counts = args;
      } else if (kw == "WIDTH") {
        one_count(width);
        have_width = true;
      } else if (kw == "HEIGHT") {
        one_count(height);
      } else if (kw == "VIEWPOINT") {
        continue;
      } else if (kw == "POINTS") {
        one_count(points_);
        have_points = true;
      } else if (kw == "DATA") {
        if (args.size() != 1 || (args[0] != "ascii" && args[0] != "binary" && args[0] != "binary_compressed"))
          throw InputError(source_, pos, "DATA must be ascii, binary or binary_compressed");
        data_ = std::string(args[0]);
        break;
      } else {
        throw InputError(source_, pos, "unknown header keyword " + quote_token(kw));
      }
    }
    if (!have_fields) throw InputError(source_, "header", "no FIELDS line");
    if (!have_width) throw InputError(source_, "header", "no WIDTH line");
    const std::size_t nf = fields_.size();
    if (sizes.size() != nf || types.size() != nf || (!counts.empty() && counts.size() != nf))
      throw InputError(source_, "header",
                       "FIELDS has " + std::to_string(nf) + " entries but SIZE/TYPE/COUNT have " +
                           std::to_string(sizes.size()) + "/" + std::to_string(types.size()) + "/" +
                           std::to_string(counts.size()));
    if (height != 0 && width > std::numeric_limits<std::uint64_t>::max() / height)
      throw InputError(source_, "header", "WIDTH x HEIGHT overflows");
    if (!have_points) points_ = width * height;
    if (points_ != width * height)
      throw InputError(
          source_, "header",
          "POINTS " + std::to_string(points_) + " is not WIDTH x HEIGHT = " + std::to_string(width * height));
    if (points_ > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()))
      throw InputError(source_, "header", "too many points: " + std::to_string(points_));
    std::size_t offset = 0;
    for (std::size_t i = 0; i < nf; ++i) {
      PcdField& f = fields_[i];
      int size = 0;
      if (!parse_number(sizes[i], size) || (size != 1 && size != 2 && size != 4 && size != 8))
        throw InputError(source_, "header", "field '" + f.name + "' has bad SIZE " + quote_token(sizes[i]));
      if (types[i].size() != 1 || (types[i][0] != 'F' && types[i][0] != 'I' && types[i][0] != 'U'))
        throw InputError(source_, "header", "field '" + f.name + "' has bad TYPE " + quote_token(types[i]));
      f.size = size;
      f.type = types[i][0];
      if (f.type == 'F' && size != 4 && size != 8)
        throw InputError(source_, "header", "field '" + f.name + "' is a float of " + std::to_string(size) + " bytes");
      if (!counts.empty() && (!parse_number(counts[i], f.count) || f.count == 0 || f.count > (1u << 20)))
        throw InputError(source_, "header", "field '" + f.name + "' has bad COUNT " + quote_token(counts[i]));
      f.offset = offset;
      offset += static_cast<std::size_t>(f.size) * f.count;
      const int s = pcd_slot(f.name);
      if (s >= 0 && f.count == 1 && !field_[s]) {
        if (s == kRgb && f.size != 4)
          throw InputError(source_, "header", "field '" + f.name + "' must have SIZE 4 (packed colour)");
        field_[s] = &f;
        slot_[s] = true;
      }
    }
    point_size_ = offset;
    if (points_ > 0 && point_size_ > std::numeric_limits<std::uint32_t>::max() / points_)
      throw InputError(source_, "header", "POINTS x point size exceeds 4 GiB");
    if (!slot_[kX] || !slot_[kY] || !slot_[kZ]) throw InputError(source_, "header", "fields x, y, z are required");
  }

  // Stores point i from the decoded slot values.
  void store(Eigen::Index i, const double* v, std::uint32_t rgb) {
    float* p = xyz_.row(i).data();
    for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(v[kX + k]);
    if (normals_.rows())
      for (int k = 0; k < 3; ++k) normals_(i, k) = static_cast<float>(v[kNx + k]);
    if (colors_.rows()) unpack_rgb(rgb, colors_.row(i).data());
  }

  // Array-of-structures layout (DATA binary); `soa`: the structure-of-arrays layout of binary_compressed.
  void read_binary(const unsigned char* data, bool soa) {
    const Eigen::Index n = xyz_.rows();
    const bool swap = std::endian::native == std::endian::big;
    double v[kSlots] = {};
    for (Eigen::Index i = 0; i < n; ++i) {
      std::uint32_t rgb = 0;
      for (int s = 0; s < kSlots; ++s) {
        const PcdField* f = field_[s];
        if (!f) continue;
        const unsigned char* p = soa ? data + f->offset * points_ + static_cast<std::size_t>(i) * f->size
                                     : data + static_cast<std::size_t>(i) * point_size_ + f->offset;
        if (s == kRgb)
          rgb = load<std::uint32_t>(p, swap);
        else
          v[s] = decode_pcd(p, *f);
      }
      store(i, v, rgb);
    }
  }

  void read_compressed(std::string_view body, std::size_t at, Eigen::Index n) {
    if (body.size() < 8) throw InputError(source_, byte_pos(at), "binary_compressed data lacks its 8-byte size header");
    const auto* p = reinterpret_cast<const unsigned char*>(body.data());
    const bool swap = std::endian::native == std::endian::big;
    const std::uint32_t csize = load<std::uint32_t>(p, swap);
    const std::uint32_t usize = load<std::uint32_t>(p + 4, swap);
    if (csize > body.size() - 8)
      throw InputError(source_, byte_pos(at),
                       "compressed size " + std::to_string(csize) + " exceeds the " + std::to_string(body.size() - 8) +
                           " bytes that follow");
    const std::uint64_t expect = points_ * point_size_;
    if (usize != expect)
      throw InputError(
          source_, byte_pos(at + 4),
          "uncompressed size " + std::to_string(usize) + " is not POINTS x point size = " + std::to_string(expect));
    // LZF expands at most 264 bytes out of a 3-byte back reference: a larger claim is corrupt data.
    if (static_cast<std::uint64_t>(usize) > static_cast<std::uint64_t>(csize) * 88 + 264)
      throw InputError(source_, byte_pos(at + 4),
                       "uncompressed size " + std::to_string(usize) + " is impossible for " + std::to_string(csize) +
                           " compressed bytes");
    std::vector<unsigned char> raw(usize);
    if (usize > 0) {
      const unsigned int got = lzf_decompress(p + 8, csize, raw.data(), usize);
      if (got != usize)
        throw InputError(
            source_, byte_pos(at + 8),
            "LZF data is corrupt (decompressed " + std::to_string(got) + " of " + std::to_string(usize) + " bytes)");
    }
    alloc(n);
    read_binary(raw.data(), true);
  }

  void read_ascii(std::string_view body, std::size_t first_line) {
    const Eigen::Index n = xyz_.rows();
    LineScanner lines(body, first_line);
    std::string_view line, tok;
    double v[kSlots] = {};
    for (Eigen::Index i = 0; i < n;) {
      if (!lines.next(line))
        throw InputError(source_, line_pos(lines.line() + 1),
                         "unexpected end of file after " + std::to_string(i) + " of " + std::to_string(n) + " points");
      LineTokens tk(line);
      if (!tk.next(tok)) continue;  // blank line
      std::uint32_t rgb = 0;
      std::uint64_t col = 0;
      for (const PcdField& f : fields_) {
        const int s = pcd_slot(f.name);
        const bool keep = s >= 0 && field_[s] == &f;
        for (std::uint64_t k = 0; k < f.count; ++k, ++col) {
          if (col > 0 && !tk.next(tok))
            throw InputError(source_, line_pos(lines.line()),
                             "point " + std::to_string(i) + " has " + std::to_string(col) + " values, expected " +
                                 std::to_string(values_per_point()));
          double d = 0;
          if (!parse_number(tok, d))
            throw InputError(source_, line_pos(lines.line()), "not a number: " + quote_token(tok));
          if (!keep) continue;
          if (s == kRgb) {
            if (f.type == 'F') {
              const float fl = static_cast<float>(d);
              std::memcpy(&rgb, &fl, 4);
            } else {
              rgb = d >= 0 && d <= 4294967295.0 ? static_cast<std::uint32_t>(d) : 0;
            }
          } else {
            v[s] = d;
          }
        }
      }
      if (tk.next(tok))
        throw InputError(
            source_, line_pos(lines.line()),
            "point " + std::to_string(i) + " has more than " + std::to_string(values_per_point()) + " values");
      store(i, v, rgb);
      ++i;
    }
  }

  const std::string& source_;           // input name for errors
  std::vector<PcdField> fields_;        // header fields in order
  const PcdField* field_[kSlots] = {};  // the field kept for each slot
  bool slot_[kSlots] = {};              // which slots the file has
  std::uint64_t points_ = 0;            // declared points
  std::size_t point_size_ = 0;          // bytes per point
  std::string data_;                    // DATA encoding
  Points3f xyz_;                        // positions (NaN rows dropped later)
  Points3f normals_;                    // normals or 0 rows
  Colors3u8 colors_;                    // colours or 0 rows
};

}  // namespace

PointCloud parse_point_cloud(std::string_view bytes, std::string_view format, const std::string& source) {
  std::string f(format);
  for (char& c : f)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  if (f == "ply") return parse_ply_cloud(bytes, source);
  if (f == "pcd") return PcdParser(source).run(bytes);
  throw InputError(source, "", "unknown point cloud format '" + f + "' (expected ply or pcd)");
}

PointCloud read_point_cloud(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != "ply" && ext != "pcd")
    throw InputError(path.string(), "", "unknown point cloud extension '." + ext + "' (expected .ply or .pcd)");
  return parse_point_cloud(read_file_bytes(path), ext, path.string());
}

}  // namespace mrf3d

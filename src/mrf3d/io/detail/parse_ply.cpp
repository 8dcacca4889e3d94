#include "mrf3d/io/detail/parse_ply.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d::io_detail {
namespace {

enum class PlyType : std::uint8_t { i8, u8, i16, u16, i32, u32, f32, f64 };

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::i8:
    case PlyType::u8:
      return 1;
    case PlyType::i16:
    case PlyType::u16:
      return 2;
    case PlyType::i32:
    case PlyType::u32:
    case PlyType::f32:
      return 4;
    case PlyType::f64:
      return 8;
  }
  return 1;
}
bool is_float(PlyType t) { return t == PlyType::f32 || t == PlyType::f64; }

void type_range(PlyType t, double& lo, double& hi) {
  switch (t) {
    case PlyType::i8:
      lo = -128;
      hi = 127;
      return;
    case PlyType::u8:
      lo = 0;
      hi = 255;
      return;
    case PlyType::i16:
      lo = -32768;
      hi = 32767;
      return;
    case PlyType::u16:
      lo = 0;
      hi = 65535;
      return;
    case PlyType::i32:
      lo = -2147483648.0;
      hi = 2147483647.0;
      return;
    case PlyType::u32:
      lo = 0;
      hi = 4294967295.0;
      return;
    default:
      lo = -std::numeric_limits<double>::infinity();
      hi = -lo;
      return;
  }
}

bool parse_type(std::string_view s, PlyType& t) {
  struct Name {
    std::string_view name;
    PlyType type;
  };
  static constexpr Name kNames[] = {
      {"char", PlyType::i8},   {"int8", PlyType::i8},     {"uchar", PlyType::u8},   {"uint8", PlyType::u8},
      {"short", PlyType::i16}, {"int16", PlyType::i16},   {"ushort", PlyType::u16}, {"uint16", PlyType::u16},
      {"int", PlyType::i32},   {"int32", PlyType::i32},   {"uint", PlyType::u32},   {"uint32", PlyType::u32},
      {"float", PlyType::f32}, {"float32", PlyType::f32}, {"double", PlyType::f64}, {"float64", PlyType::f64}};
  for (const Name& n : kNames)
    if (n.name == s) {
      t = n.type;
      return true;
    }
  return false;
}

double decode(const unsigned char* p, PlyType t, bool swap) {
  switch (t) {
    case PlyType::i8:
      return static_cast<std::int8_t>(p[0]);
    case PlyType::u8:
      return p[0];
    case PlyType::i16:
      return load<std::int16_t>(p, swap);
    case PlyType::u16:
      return load<std::uint16_t>(p, swap);
    case PlyType::i32:
      return load<std::int32_t>(p, swap);
    case PlyType::u32:
      return load<std::uint32_t>(p, swap);
    case PlyType::f32:
      return load<float>(p, swap);
    case PlyType::f64:
      return load<double>(p, swap);
  }
  return 0;
}

struct Property {
  std::string name;                  // property name
  PlyType type = PlyType::f32;       // scalar type, or the list's item type
  bool list = false;                 // a list property
  PlyType count_type = PlyType::u8;  // the list's count type
  int slot = -1;                     // what the reader keeps it as (-1: skipped)
};

struct Element {
  std::string name;                  // element name
  std::uint64_t count = 0;           // declared item count
  std::vector<Property> properties;  // in file order
  std::size_t line = 0;              // header line of the declaration
};

enum Slot { kX, kY, kZ, kNx, kNy, kNz, kR, kG, kB, kSlots };

int vertex_slot(std::string_view n) {
  static constexpr std::string_view kNames[][2] = {{"x", "x"},   {"y", "y"},     {"z", "z"},
                                                   {"nx", "nx"}, {"ny", "ny"},   {"nz", "nz"},
                                                   {"red", "r"}, {"green", "g"}, {"blue", "b"}};
  for (int s = 0; s < kSlots; ++s)
    if (n == kNames[s][0] || n == kNames[s][1]) return s;
  return -1;
}

// Reads values from the binary body, bounds-checked.
class BinarySource {
 public:
  BinarySource(std::string_view body, std::size_t base, bool swap, const std::string& source)
      : p_(reinterpret_cast<const unsigned char*>(body.data())),
        begin_(p_),
        end_(p_ + body.size()),
        base_(base),
        swap_(swap),
        source_(source) {}
  double scalar(PlyType t, const Element& e, std::uint64_t item) {
    const std::size_t n = type_size(t);
    if (static_cast<std::size_t>(end_ - p_) < n) truncated(e, item);
    const double v = decode(p_, t, swap_);
    p_ += n;
    return v;
  }
  void skip(PlyType t, std::uint64_t count, const Element& e, std::uint64_t item) {
    const std::size_t n = type_size(t);
    if (count > static_cast<std::uint64_t>(end_ - p_) / n) truncated(e, item);
    p_ += count * n;
  }
  std::string position() const { return byte_pos(base_ + static_cast<std::size_t>(p_ - begin_)); }
  std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
  [[noreturn]] void truncated(const Element& e, std::uint64_t item) const {
    throw InputError(source_, position(),
                     "truncated binary data in element '" + e.name + "' item " + std::to_string(item) + " of " +
                         std::to_string(e.count));
  }

 private:
  const unsigned char* p_;      // read position
  const unsigned char* begin_;  // start of the body
  const unsigned char* end_;    // end of the file
  std::size_t base_;            // file offset of the body
  bool swap_;                   // big endian on this little-endian host (or vice versa)
  const std::string& source_;   // input name for errors
};

// Reads values from the ascii body, one token each.
class AsciiSource {
 public:
  AsciiSource(std::string_view body, std::size_t first_line, const std::string& source)
      : ts_(body, first_line), source_(source) {}
  double scalar(PlyType t, const Element& e, std::uint64_t item) {
    std::string_view tok;
    if (!ts_.next(tok))
      throw InputError(source_, position(),
                       "unexpected end of file in element '" + e.name + "' item " + std::to_string(item) + " of " +
                           std::to_string(e.count));
    double v;
    if (!parse_number(tok, v))
      throw InputError(source_, position(), "not a number: " + quote_token(tok) + " in element '" + e.name + "'");
    if (!is_float(t)) {
      double lo, hi;
      type_range(t, lo, hi);
      if (!(v == std::floor(v)) || v < lo || v > hi)
        throw InputError(
            source_, position(),
            "value " + quote_token(tok) + " is not a valid integer of its declared type in element '" + e.name + "'");
    }
    return v;
  }
  void skip(PlyType t, std::uint64_t count, const Element& e, std::uint64_t item) {
    for (std::uint64_t k = 0; k < count; ++k) scalar(t, e, item);
  }
  std::string position() const { return line_pos(ts_.line()); }
  std::size_t remaining() const { return ts_.remaining(); }

 private:
  TokenStream ts_;             // tokens of the body
  const std::string& source_;  // input name for errors
};

std::string format_index(double d) {
  if (std::isfinite(d) && d == std::floor(d) && std::fabs(d) < 1e18) return std::to_string(static_cast<long long>(d));
  return std::to_string(d);
}

std::uint8_t to_color(double v, PlyType t) {
  if (is_float(t)) v = std::round(v * 255.0);
  if (!(v > 0)) return 0;  // also NaN
  return v >= 255 ? 255 : static_cast<std::uint8_t>(v);
}

class PlyParser {
 public:
  PlyParser(const std::string& source, bool read_faces, bool reject_nonfinite)
      : source_(source), read_faces_(read_faces), reject_nonfinite_(reject_nonfinite) {}

  PlyData run(std::string_view bytes) {
    LineScanner lines(bytes);
    parse_header(lines);
    const std::string_view body = bytes.substr(lines.offset());
    if (format_ == Format::ascii) {
      AsciiSource src(body, lines.line() + 1, source_);
      read_body(src);
    } else {
      BinarySource src(body, lines.offset(), format_ == Format::big, source_);
      read_body(src);
    }
    if (!have_vertices_) throw InputError(source_, "header", "no vertex element");
    if (faces_before_vertices_) {
      const std::int32_t n = static_cast<std::int32_t>(out_.vertices.rows());
      for (std::size_t i = 0; i < out_.triangles.size(); ++i)
        if (out_.triangles[i] >= n)
          throw InputError(source_, "element 'face'",
                           "vertex index " + std::to_string(out_.triangles[i]) + " out of range (" + std::to_string(n) +
                               " vertices)");
    }
    return std::move(out_);
  }

 private:
  enum class Format { ascii, little, big };

  [[noreturn]] void header_error(std::size_t line, const std::string& what) const {
    throw InputError(source_, line_pos(line), what);
  }

  void parse_header(LineScanner& lines) {
    std::string_view line;
    if (!lines.next(line) || line != "ply") header_error(1, "not a PLY file (first line is not 'ply')");
    bool have_format = false;
    for (;;) {
      if (!lines.next(line)) throw InputError(source_, "header", "no 'end_header' line");
      LineTokens tk(line);
      std::string_view kw;
      if (!tk.next(kw)) continue;
      if (kw == "comment" || kw == "obj_info") continue;
      if (kw == "end_header") break;
      std::string_view a, b, c, d;
      if (kw == "format") {
        if (!tk.next(a) || !tk.next(b)) header_error(lines.line(), "format line needs a format and a version");
        if (a == "ascii")
          format_ = Format::ascii;
        else if (a == "binary_little_endian")
          format_ = Format::little;
        else if (a == "binary_big_endian")
          format_ = Format::big;
        else
          header_error(lines.line(), "unknown format " + quote_token(a));
        if (b != "1.0" && b != "1") header_error(lines.line(), "unsupported PLY version " + quote_token(b));
        have_format = true;
      } else if (kw == "element") {
        Element e;
        std::uint64_t count = 0;
        if (!tk.next(a) || !tk.next(b) || !parse_number(b, count))
          header_error(lines.line(), "element line needs a name and a non-negative count");
        e.name = std::string(a);
        e.count = count;
        e.line = lines.line();
        elements_.push_back(std::move(e));
      } else if (kw == "property") {
        if (elements_.empty()) header_error(lines.line(), "property before any element");
        Element& e = elements_.back();
        Property p;
        if (!tk.next(a)) header_error(lines.line(), "property line needs a type and a name");
        if (a == "list") {
          if (!tk.next(b) || !tk.next(c) || !tk.next(d))
            header_error(lines.line(), "list property needs a count type, an item type and a name");
          if (!parse_type(b, p.count_type) || is_float(p.count_type))
            header_error(lines.line(), "bad list count type " + quote_token(b));
          if (!parse_type(c, p.type)) header_error(lines.line(), "unknown property type " + quote_token(c));
          p.list = true;
          p.name = std::string(d);
        } else {
          if (!parse_type(a, p.type)) header_error(lines.line(), "unknown property type " + quote_token(a));
          if (!tk.next(b)) header_error(lines.line(), "property line needs a name");
          p.name = std::string(b);
        }
        if (e.name == "vertex" && !p.list) p.slot = vertex_slot(p.name);
        if (e.name == "face" && p.list && (p.name == "vertex_indices" || p.name == "vertex_index")) p.slot = 0;
        for (const Property& q : e.properties)
          if (p.slot >= 0 && q.slot == p.slot) p.slot = -1;  // a repeated name: keep the first
        e.properties.push_back(std::move(p));
      } else {
        header_error(lines.line(), "unknown header keyword " + quote_token(kw));
      }
    }
    if (!have_format) throw InputError(source_, "header", "no format line");
  }

  // Smallest number of body bytes one item of e can take.
  std::size_t min_item_bytes(const Element& e) const {
    std::size_t n = 0;
    for (const Property& p : e.properties)
      n += format_ == Format::ascii ? 2 : type_size(p.list ? p.count_type : p.type);
    return n;
  }

  template <class Source>
  void check_count(const Element& e, const Source& src) const {
    const std::size_t m = min_item_bytes(e);
    if (m > 0 && e.count > (src.remaining() + 1) / m)
      throw InputError(source_, src.position(),
                       "header declares " + std::to_string(e.count) + " items of element '" + e.name + "' but only " +
                           std::to_string(src.remaining()) + " bytes of data follow");
  }

  template <class Source>
  std::uint64_t list_count(Source& src, const Property& p, const Element& e, std::uint64_t item) {
    const double n = src.scalar(p.count_type, e, item);
    if (n < 0)
      throw InputError(source_, src.position(),
                       "negative list count in element '" + e.name + "' item " + std::to_string(item));
    return static_cast<std::uint64_t>(n);
  }

  template <class Source>
  void read_body(Source& src) {
    bool faces_done = !read_faces_;
    for (const Element& e : elements_) {
      if (have_vertices_ && faces_done) break;  // everything needed is read
      if (e.properties.empty()) continue;       // nothing stored for its items
      check_count(e, src);
      if (e.name == "vertex" && !have_vertices_) {
        read_vertices(src, e);
      } else if (e.name == "face" && !faces_done) {
        read_faces(src, e);
        faces_done = true;
      } else {
        skip_element(src, e);
      }
    }
  }

  template <class Source>
  void skip_element(Source& src, const Element& e) {
    for (std::uint64_t i = 0; i < e.count; ++i)
      for (const Property& p : e.properties) {
        if (p.list)
          src.skip(p.type, list_count(src, p, e, i), e, i);
        else
          src.skip(p.type, 1, e, i);
      }
  }

  template <class Source>
  void read_vertices(Source& src, const Element& e) {
    bool has[kSlots] = {};
    PlyType color_type = PlyType::u8;
    for (const Property& p : e.properties)
      if (p.slot >= 0) {
        has[p.slot] = true;
        if (p.slot == kR) color_type = p.type;
      }
    if (!has[kX] || !has[kY] || !has[kZ]) header_error(e.line, "element 'vertex' lacks one of the properties x, y, z");
    if (e.count > static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max()))
      header_error(e.line, "too many vertices: " + std::to_string(e.count));
    const bool normals = has[kNx] && has[kNy] && has[kNz];
    const bool colors = has[kR] && has[kG] && has[kB];
    const Eigen::Index n = static_cast<Eigen::Index>(e.count);
    out_.vertices.resize(n, 3);
    if (normals) out_.normals.resize(n, 3);
    if (colors) out_.colors.resize(n, 3);
    double v[kSlots] = {};
    for (Eigen::Index i = 0; i < n; ++i) {
      for (const Property& p : e.properties) {
        if (p.list) {
          src.skip(p.type, list_count(src, p, e, i), e, i);
        } else if (p.slot >= 0) {
          v[p.slot] = src.scalar(p.type, e, i);
        } else {
          src.skip(p.type, 1, e, i);
        }
      }
      float* row = out_.vertices.row(i).data();
      row[0] = static_cast<float>(v[kX]);
      row[1] = static_cast<float>(v[kY]);
      row[2] = static_cast<float>(v[kZ]);
      if (reject_nonfinite_ && !(std::isfinite(row[0]) && std::isfinite(row[1]) && std::isfinite(row[2])))
        throw InputError(source_, src.position(),
                         "vertex " + std::to_string(i) + " has a non-finite or out-of-range coordinate");
      if (normals) {
        float* nr = out_.normals.row(i).data();
        nr[0] = static_cast<float>(v[kNx]);
        nr[1] = static_cast<float>(v[kNy]);
        nr[2] = static_cast<float>(v[kNz]);
      }
      if (colors) {
        std::uint8_t* c = out_.colors.row(i).data();
        c[0] = to_color(v[kR], color_type);
        c[1] = to_color(v[kG], color_type);
        c[2] = to_color(v[kB], color_type);
      }
    }
    have_vertices_ = true;
  }

  template <class Source>
  void read_faces(Source& src, const Element& e) {
    const Property* indices = nullptr;
    for (const Property& p : e.properties)
      if (p.slot == 0) indices = &p;
    if (!indices) header_error(e.line, "element 'face' has no list property 'vertex_indices' or 'vertex_index'");
    faces_before_vertices_ = !have_vertices_;
    const double limit = have_vertices_ ? static_cast<double>(out_.vertices.rows())
                                        : static_cast<double>(std::numeric_limits<std::int32_t>::max());
    out_.triangles.reserve(static_cast<std::size_t>(e.count) * 3);
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (const Property& p : e.properties) {
        if (&p != indices) {
          if (p.list)
            src.skip(p.type, list_count(src, p, e, i), e, i);
          else
            src.skip(p.type, 1, e, i);
          continue;
        }
        const std::uint64_t k = list_count(src, p, e, i);
        if (k < 3)
          throw InputError(source_, src.position(),
                           "face " + std::to_string(i) + " has " + std::to_string(k) + " vertices (need at least 3)");
        std::int32_t first = 0, prev = 0;
        for (std::uint64_t j = 0; j < k; ++j) {
          const double d = src.scalar(p.type, e, i);
          if (!(d >= 0 && d < limit && d == std::floor(d)))
            throw InputError(source_, src.position(),
                             "face " + std::to_string(i) + " has vertex index " + format_index(d) + " out of range (" +
                                 std::to_string(out_.vertices.rows()) + " vertices)");
          const std::int32_t idx = static_cast<std::int32_t>(d);
          if (j == 0) {
            first = idx;
          } else if (j >= 2) {
            out_.triangles.push_back(first);
            out_.triangles.push_back(prev);
            out_.triangles.push_back(idx);
          }
          prev = idx;
        }
      }
    }
  }

  const std::string& source_;           // input name for errors
  bool read_faces_;                     // parse the face element
  bool reject_nonfinite_;               // throw on non-finite coordinates
  Format format_ = Format::ascii;       // body encoding
  std::vector<Element> elements_;       // header declarations in order
  bool have_vertices_ = false;          // the vertex element has been read
  bool faces_before_vertices_ = false;  // face indices could not be range-checked while reading
  PlyData out_;                         // the result
};

}  // namespace

PlyData parse_ply(std::string_view bytes, const std::string& source, bool read_faces, bool reject_nonfinite) {
  return PlyParser(source, read_faces, reject_nonfinite).run(bytes);
}

}  // namespace mrf3d::io_detail

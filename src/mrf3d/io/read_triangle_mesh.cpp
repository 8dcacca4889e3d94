#include "mrf3d/io/read_triangle_mesh.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>
#include <vector>

#include "mrf3d/io/detail/parse_ply.h"
#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using namespace io_detail;

constexpr std::int64_t kMaxVertices = std::numeric_limits<std::int32_t>::max();

Points3f to_points(const std::vector<float>& v) {
  Points3f p(static_cast<Eigen::Index>(v.size() / 3), 3);
  if (!v.empty()) std::memcpy(p.data(), v.data(), v.size() * sizeof(float));
  return p;
}

Triangles3i to_triangles(const std::vector<std::int32_t>& t) {
  Triangles3i m(static_cast<Eigen::Index>(t.size() / 3), 3);
  if (!t.empty()) std::memcpy(m.data(), t.data(), t.size() * sizeof(std::int32_t));
  return m;
}

std::uint8_t unit_to_byte(double v) {
  v = std::round(v * 255.0);
  if (!(v > 0)) return 0;
  return v >= 255 ? 255 : static_cast<std::uint8_t>(v);
}

TriangleMesh make_mesh(Points3f vertices, std::vector<std::int32_t>& triangles, const std::string& source) {
  if (triangles.empty()) throw InputError(source, "", "no triangles");
  try {
    return TriangleMesh(std::move(vertices), to_triangles(triangles));
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw InputError(source, "", e.what());
  }
}

// ---- PLY ----
TriangleMesh parse_ply_mesh(std::string_view bytes, const std::string& source) {
  PlyData d = parse_ply(bytes, source, /*read_faces=*/true, /*reject_nonfinite=*/true);
  TriangleMesh m = make_mesh(std::move(d.vertices), d.triangles, source);
  if (d.normals.rows() > 0) m.set_vertex_normals(std::move(d.normals));
  if (d.colors.rows() > 0) m.set_vertex_colors(std::move(d.colors));
  return m;
}

// ---- OBJ ----
// Reads up to `max` numbers from the rest of a line (stopping at '#'); returns how many.
int read_numbers(LineTokens& tk, double* out, int max, const std::string& source, std::size_t line) {
  int n = 0;
  std::string_view tok;
  while (tk.next(tok)) {
    if (tok.front() == '#') break;
    if (n == max) throw InputError(source, line_pos(line), "too many values");
    if (!parse_number(tok, out[n])) throw InputError(source, line_pos(line), "not a number: " + quote_token(tok));
    ++n;
  }
  return n;
}

// Resolves a 1-based (or negative, relative) OBJ index against `count` elements defined so far; -1 if invalid.
std::int64_t resolve_obj_index(std::int64_t i, std::size_t count) {
  const std::int64_t n = static_cast<std::int64_t>(count);
  if (i > 0 && i <= n) return i - 1;
  if (i < 0 && -i <= n) return n + i;
  return -1;
}

// corner_uv (optional): filled with the (u, v) of every triangle corner (6 floats per triangle), or cleared when
// some face corner names no texture coordinate.
TriangleMesh parse_obj(std::string_view bytes, const std::string& source, std::vector<float>* corner_uv = nullptr) {
  std::vector<float> xyz, rgb, vn, vt, tri_uv;
  std::vector<std::int32_t> tris, corner_v, corner_t, vertex_normal;
  bool all_uv = corner_uv != nullptr;
  bool all_colors = true, normals_ok = true;
  LineScanner lines(bytes);
  std::string_view line, kw, tok;
  while (lines.next(line)) {
    LineTokens tk(line);
    if (!tk.next(kw) || kw.front() == '#') continue;
    if (kw == "v") {
      double v[7];
      const int n = read_numbers(tk, v, 7, source, lines.line());
      if (n < 3) throw InputError(source, line_pos(lines.line()), "vertex needs 3 coordinates");
      for (int k = 0; k < 3; ++k) {
        const float f = static_cast<float>(v[k]);
        if (!std::isfinite(f)) throw InputError(source, line_pos(lines.line()), "non-finite vertex coordinate");
        xyz.push_back(f);
      }
      if (xyz.size() / 3 > static_cast<std::size_t>(kMaxVertices))
        throw InputError(source, line_pos(lines.line()), "too many vertices");
      if (n >= 6) {  // "v x y z r g b" (colour extension); 4 or 5 values: a weight, ignored
        for (int k = 3; k < 6; ++k) rgb.push_back(static_cast<float>(v[k]));
      } else {
        all_colors = false;
      }
      vertex_normal.push_back(-1);
    } else if (kw == "vn") {
      double v[3];
      bool ok = true;
      int n = 0;
      while (tk.next(tok) && tok.front() != '#')
        if (n >= 3 || !parse_number(tok, v[n++])) ok = false;
      if (!ok || n != 3) normals_ok = false;  // vn is optional data: a bad one only drops the normals
      for (int k = 0; k < 3; ++k) vn.push_back(ok && n == 3 ? static_cast<float>(v[k]) : 0.0f);
    } else if (kw == "vt" && all_uv) {
      double v[3] = {0, 0, 0};
      int n = 0;
      bool ok = true;
      while (tk.next(tok) && tok.front() != '#')
        if (n >= 3 || !parse_number(tok, v[n++])) ok = false;
      if (!ok || n < 2 || !std::isfinite(v[0]) || !std::isfinite(v[1])) all_uv = false;  // optional data
      vt.push_back(static_cast<float>(v[0]));
      vt.push_back(static_cast<float>(v[1]));
    } else if (kw == "f") {
      corner_v.clear();
      corner_t.clear();
      const std::size_t nv = xyz.size() / 3;
      while (tk.next(tok)) {
        if (tok.front() == '#') break;
        const std::size_t s1 = tok.find('/');
        std::int64_t i = 0;
        if (!parse_number(tok.substr(0, s1), i))
          throw InputError(source, line_pos(lines.line()), "bad face vertex " + quote_token(tok));
        const std::int64_t vi = resolve_obj_index(i, nv);
        if (vi < 0)
          throw InputError(
              source, line_pos(lines.line()),
              "face vertex index " + std::to_string(i) + " out of range (" + std::to_string(nv) + " vertices so far)");
        corner_v.push_back(static_cast<std::int32_t>(vi));
        if (all_uv) {  // the texture reference "v/vt" or "v/vt/vn"
          std::int64_t ti = -1;
          if (s1 != std::string_view::npos) {
            const std::size_t s2 = tok.find('/', s1 + 1);
            std::int64_t j = 0;
            if (parse_number(tok.substr(s1 + 1, s2 == std::string_view::npos ? s2 : s2 - s1 - 1), j))
              ti = resolve_obj_index(j, vt.size() / 2);
          }
          if (ti < 0) all_uv = false;
          corner_t.push_back(static_cast<std::int32_t>(ti));
        }
        // The normal reference ("v//vn" or "v/vt/vn"): per-vertex normals are kept only if consistent.
        std::int64_t ni = -1;
        if (s1 != std::string_view::npos) {
          const std::size_t s2 = tok.find('/', s1 + 1);
          if (s2 != std::string_view::npos) {
            std::int64_t j = 0;
            if (parse_number(tok.substr(s2 + 1), j)) ni = resolve_obj_index(j, vn.size() / 3);
          }
        }
        std::int32_t& slot = vertex_normal[static_cast<std::size_t>(vi)];
        if (ni < 0 || (slot >= 0 && slot != ni))
          normals_ok = false;
        else
          slot = static_cast<std::int32_t>(ni);
      }
      if (corner_v.size() < 3)
        throw InputError(source, line_pos(lines.line()),
                         "face has " + std::to_string(corner_v.size()) + " vertices (need at least 3)");
      for (std::size_t k = 2; k < corner_v.size(); ++k) {
        tris.push_back(corner_v[0]);
        tris.push_back(corner_v[k - 1]);
        tris.push_back(corner_v[k]);
        if (all_uv)
          for (std::size_t c : {std::size_t{0}, k - 1, k}) {
            tri_uv.push_back(vt[static_cast<std::size_t>(corner_t[c]) * 2]);
            tri_uv.push_back(vt[static_cast<std::size_t>(corner_t[c]) * 2 + 1]);
          }
      }
    }
    // Everything else (vt, g, o, s, usemtl, mtllib, l, p, ...) is skipped.
  }
  const Eigen::Index nv = static_cast<Eigen::Index>(xyz.size() / 3);
  TriangleMesh m = make_mesh(to_points(xyz), tris, source);
  if (all_colors && nv > 0) {
    Colors3u8 c(nv, 3);
    for (Eigen::Index i = 0; i < nv * 3; ++i) c.data()[i] = unit_to_byte(rgb[static_cast<std::size_t>(i)]);
    m.set_vertex_colors(std::move(c));
  }
  if (normals_ok && !vn.empty()) {
    Points3f n(nv, 3);
    for (Eigen::Index i = 0; i < nv && normals_ok; ++i) {
      const std::int32_t j = vertex_normal[static_cast<std::size_t>(i)];
      if (j < 0) {
        normals_ok = false;
        break;
      }
      for (int k = 0; k < 3; ++k) n(i, k) = vn[static_cast<std::size_t>(j) * 3 + k];
    }
    if (normals_ok) m.set_vertex_normals(std::move(n));
  }
  if (corner_uv) {
    corner_uv->clear();
    if (all_uv) corner_uv->swap(tri_uv);
  }
  return m;
}

// ---- OFF ----
// Next line with content (comments after '#' removed); false at the end.
bool next_content_line(LineScanner& lines, std::string_view& line) {
  while (lines.next(line)) {
    const std::size_t h = line.find('#');
    if (h != std::string_view::npos) line = line.substr(0, h);
    for (char c : line)
      if (!is_space(c)) return true;
  }
  return false;
}

TriangleMesh parse_off(std::string_view bytes, const std::string& source) {
  LineScanner lines(bytes);
  std::string_view line, tok;
  if (!next_content_line(lines, line)) throw InputError(source, "line 1", "empty file");
  LineTokens head(line);
  head.next(tok);
  if (tok.size() < 3 || tok.substr(tok.size() - 3) != "OFF")
    throw InputError(source, line_pos(lines.line()), "not an OFF file (header " + quote_token(tok) + ")");
  std::string_view prefix = tok.substr(0, tok.size() - 3);
  bool has_tex = false, has_color = false, has_normal = false;
  if (prefix.substr(0, 2) == "ST") {
    has_tex = true;
    prefix.remove_prefix(2);
  }
  if (!prefix.empty() && prefix.front() == 'C') {
    has_color = true;
    prefix.remove_prefix(1);
  }
  if (!prefix.empty() && prefix.front() == 'N') {
    has_normal = true;
    prefix.remove_prefix(1);
  }
  if (!prefix.empty()) throw InputError(source, line_pos(lines.line()), "unsupported OFF variant " + quote_token(tok));
  (void)has_tex;  // texture coordinates follow the colour and are ignored with the rest of the line

  // Counts: on the header line or the next content line.
  std::uint64_t counts[3] = {0, 0, 0};
  int nc = 0;
  LineTokens* tk = &head;
  LineTokens next_tk{std::string_view()};
  if (!head.next(tok)) {
    if (!next_content_line(lines, line)) throw InputError(source, line_pos(lines.line()), "missing vertex/face counts");
    next_tk = LineTokens(line);
    tk = &next_tk;
    if (!tk->next(tok)) tok = {};
  }
  do {
    if (nc == 3) break;
    if (!parse_number(tok, counts[nc]))
      throw InputError(source, line_pos(lines.line()), "bad count " + quote_token(tok));
    ++nc;
  } while (tk->next(tok));
  if (nc < 2) throw InputError(source, line_pos(lines.line()), "header needs vertex and face counts");
  const std::uint64_t nv = counts[0], nf = counts[1];
  const std::uint64_t rem = lines.remaining() + 1;
  if (nv > static_cast<std::uint64_t>(kMaxVertices) || nv > rem / 6 || nf > rem / 8 || nv * 6 + nf * 8 > rem)
    throw InputError(source, line_pos(lines.line()),
                     "header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                         " faces but only " + std::to_string(lines.remaining()) + " bytes follow");

  const int want = 3 + (has_normal ? 3 : 0) + (has_color ? 3 : 0);
  Points3f v(static_cast<Eigen::Index>(nv), 3);
  Points3f normals(has_normal ? static_cast<Eigen::Index>(nv) : 0, 3);
  Colors3u8 colors(has_color ? static_cast<Eigen::Index>(nv) : 0, 3);
  for (std::uint64_t i = 0; i < nv; ++i) {
    if (!next_content_line(lines, line))
      throw InputError(source, line_pos(lines.line()),
                       "unexpected end of file: " + std::to_string(i) + " of " + std::to_string(nv) + " vertices");
    LineTokens lt(line);
    double val[9];
    bool color_is_float = false;
    int n = 0;
    while (n < want && lt.next(tok)) {
      if (!parse_number(tok, val[n]))
        throw InputError(source, line_pos(lines.line()), "not a number: " + quote_token(tok));
      if (n >= want - 3 && has_color && tok.find_first_of(".eE") != std::string_view::npos) color_is_float = true;
      ++n;
    }
    if (n < want)
      throw InputError(
          source, line_pos(lines.line()),
          "vertex " + std::to_string(i) + " has " + std::to_string(n) + " values, expected " + std::to_string(want));
    const Eigen::Index r = static_cast<Eigen::Index>(i);
    for (int k = 0; k < 3; ++k) {
      v(r, k) = static_cast<float>(val[k]);
      if (!std::isfinite(v(r, k)))
        throw InputError(source, line_pos(lines.line()),
                         "vertex " + std::to_string(i) + " has a non-finite coordinate");
    }
    int at = 3;
    if (has_normal) {
      for (int k = 0; k < 3; ++k) normals(r, k) = static_cast<float>(val[at + k]);
      at += 3;
    }
    if (has_color)
      for (int k = 0; k < 3; ++k) {
        const double c = color_is_float ? val[at + k] * 255.0 : val[at + k];
        colors(r, k) = unit_to_byte(c / 255.0);
      }
  }
  std::vector<std::int32_t> tris;
  tris.reserve(static_cast<std::size_t>(nf) * 3);
  for (std::uint64_t i = 0; i < nf; ++i) {
    if (!next_content_line(lines, line))
      throw InputError(source, line_pos(lines.line()),
                       "unexpected end of file: " + std::to_string(i) + " of " + std::to_string(nf) + " faces");
    LineTokens lt(line);
    std::uint64_t k = 0;
    if (!lt.next(tok) || !parse_number(tok, k))
      throw InputError(source, line_pos(lines.line()), "bad face vertex count " + quote_token(tok));
    if (k < 3)
      throw InputError(source, line_pos(lines.line()),
                       "face " + std::to_string(i) + " has " + std::to_string(k) + " vertices (need at least 3)");
    std::int32_t first = 0, prev = 0;
    for (std::uint64_t j = 0; j < k; ++j) {
      std::int64_t idx = 0;
      if (!lt.next(tok))
        throw InputError(source, line_pos(lines.line()),
                         "face " + std::to_string(i) + " lists fewer than " + std::to_string(k) + " vertices");
      if (!parse_number(tok, idx) || idx < 0 || static_cast<std::uint64_t>(idx) >= nv)
        throw InputError(
            source, line_pos(lines.line()),
            "face vertex index " + quote_token(tok) + " out of range (" + std::to_string(nv) + " vertices)");
      const std::int32_t id = static_cast<std::int32_t>(idx);
      if (j == 0) first = id;
      if (j >= 2) tris.insert(tris.end(), {first, prev, id});
      prev = id;
    }
  }
  TriangleMesh m = make_mesh(std::move(v), tris, source);
  if (has_normal) m.set_vertex_normals(std::move(normals));
  if (has_color) m.set_vertex_colors(std::move(colors));
  return m;
}

// ---- STL ----
struct VertexKey {
  std::uint32_t b[3];  // bit patterns of x, y, z (-0 folded into +0)
  bool operator==(const VertexKey& o) const { return b[0] == o.b[0] && b[1] == o.b[1] && b[2] == o.b[2]; }
};
struct VertexKeyHash {
  std::size_t operator()(const VertexKey& k) const noexcept {
    std::uint64_t h = 0x9e3779b97f4a7c15ull;
    for (std::uint32_t v : k.b) h = (h ^ v) * 0x100000001b3ull + (h >> 29);
    return static_cast<std::size_t>(h);
  }
};

// Merges exactly coincident vertices as they arrive.
class VertexMerger {
 public:
  explicit VertexMerger(std::size_t expected) { map_.reserve(expected); }
  std::int32_t add(const float p[3]) {
    VertexKey k;
    for (int i = 0; i < 3; ++i) {
      const float f = p[i] == 0.0f ? 0.0f : p[i];
      std::memcpy(&k.b[i], &f, 4);
    }
    const auto [it, inserted] = map_.try_emplace(k, static_cast<std::int32_t>(xyz_.size() / 3));
    if (inserted) xyz_.insert(xyz_.end(), p, p + 3);
    return it->second;
  }
  const std::vector<float>& xyz() const { return xyz_; }

 private:
  std::unordered_map<VertexKey, std::int32_t, VertexKeyHash> map_;  // position -> index
  std::vector<float> xyz_;                                          // unique positions
};

TriangleMesh parse_stl_binary(std::string_view bytes, std::uint64_t n, const std::string& source) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  const bool swap = std::endian::native == std::endian::big;
  VertexMerger merger(static_cast<std::size_t>(n) / 2 + 1);
  std::vector<std::int32_t> tris;
  tris.reserve(static_cast<std::size_t>(n) * 3);
  for (std::uint64_t t = 0; t < n; ++t) {
    const std::size_t off = 84 + static_cast<std::size_t>(t) * 50;
    for (int c = 0; c < 3; ++c) {
      float v[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = load<float>(p + off + 12 + c * 12 + k * 4, swap);
        if (!std::isfinite(v[k]))
          throw InputError(source, byte_pos(off + 12 + c * 12 + k * 4),
                           "triangle " + std::to_string(t) + " has a non-finite coordinate");
      }
      tris.push_back(merger.add(v));
    }
  }
  return make_mesh(to_points(merger.xyz()), tris, source);
}

TriangleMesh parse_stl_ascii(std::string_view bytes, const std::string& source) {
  TokenStream ts(bytes);
  std::string_view tok;
  VertexMerger merger(bytes.size() / 200 + 1);
  std::vector<std::int32_t> tris, corners;
  auto expect = [&](std::string_view word) {
    if (!ts.next(tok) || tok != word)
      throw InputError(
          source, line_pos(ts.line()),
          "expected '" + std::string(word) + "', found " + (tok.empty() ? "end of file" : quote_token(tok)));
  };
  auto number = [&]() {
    float f = 0;
    if (!ts.next(tok)) throw InputError(source, line_pos(ts.line()), "unexpected end of file");
    if (!parse_number(tok, f)) throw InputError(source, line_pos(ts.line()), "not a number: " + quote_token(tok));
    return f;
  };
  while (ts.next(tok)) {
    if (tok != "facet") continue;  // "solid name", "endsolid name"
    expect("normal");
    for (int k = 0; k < 3; ++k) number();
    expect("outer");
    expect("loop");
    corners.clear();
    for (;;) {
      tok = {};
      if (!ts.next(tok)) throw InputError(source, line_pos(ts.line()), "unexpected end of file in facet");
      if (tok == "endloop") break;
      if (tok != "vertex")
        throw InputError(source, line_pos(ts.line()), "expected 'vertex', found " + quote_token(tok));
      float v[3];
      for (int k = 0; k < 3; ++k) {
        v[k] = number();
        if (!std::isfinite(v[k])) throw InputError(source, line_pos(ts.line()), "non-finite vertex coordinate");
      }
      if (merger.xyz().size() / 3 >= static_cast<std::size_t>(kMaxVertices))
        throw InputError(source, line_pos(ts.line()), "too many vertices");
      corners.push_back(merger.add(v));
    }
    if (corners.size() < 3)
      throw InputError(source, line_pos(ts.line()),
                       "facet has " + std::to_string(corners.size()) + " vertices (need at least 3)");
    for (std::size_t k = 2; k < corners.size(); ++k) tris.insert(tris.end(), {corners[0], corners[k - 1], corners[k]});
    expect("endfacet");
  }
  return make_mesh(to_points(merger.xyz()), tris, source);
}

TriangleMesh parse_stl(std::string_view bytes, const std::string& source) {
  if (bytes.size() >= 84) {
    const std::uint64_t n = load<std::uint32_t>(reinterpret_cast<const unsigned char*>(bytes.data()) + 80,
                                                std::endian::native == std::endian::big);
    if (84 + 50 * n == bytes.size()) return parse_stl_binary(bytes, n, source);
  }
  std::size_t i = 0;
  while (i < bytes.size() && (is_space(bytes[i]) || bytes[i] == '\n')) ++i;
  if (bytes.substr(i, 5) == "solid") return parse_stl_ascii(bytes, source);
  if (bytes.size() < 84) throw InputError(source, "header", "too short for binary STL and not ascii STL");
  const std::uint64_t n = load<std::uint32_t>(reinterpret_cast<const unsigned char*>(bytes.data()) + 80,
                                              std::endian::native == std::endian::big);
  throw InputError(source, "byte 80",
                   "binary STL header says " + std::to_string(n) + " triangles (" + std::to_string(84 + 50 * n) +
                       " bytes) but the file has " + std::to_string(bytes.size()) + " bytes");
}

}  // namespace

TriangleMesh parse_triangle_mesh(std::string_view bytes, std::string_view format, const std::string& source) {
  std::string f(format);
  for (char& c : f)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  if (f == "ply") return parse_ply_mesh(bytes, source);
  if (f == "obj") return parse_obj(bytes, source);
  if (f == "off") return parse_off(bytes, source);
  if (f == "stl") return parse_stl(bytes, source);
  throw InputError(source, "", "unknown mesh format '" + f + "' (expected ply, obj, off or stl)");
}

TriangleMesh read_triangle_mesh(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext != "ply" && ext != "obj" && ext != "off" && ext != "stl")
    throw InputError(path.string(), "", "unknown mesh extension '." + ext + "' (expected .ply, .obj, .off or .stl)");
  return parse_triangle_mesh(read_file_bytes(path), ext, path.string());
}

TexturedTriangleMesh read_textured_triangle_mesh(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  TexturedTriangleMesh out;
  if (ext != "obj") {
    out.mesh = read_triangle_mesh(path);
    return out;
  }
  std::vector<float> uv;
  out.mesh = parse_obj(read_file_bytes(path), path.string(), &uv);
  if (!uv.empty()) {
    out.corner_uv.resize(static_cast<Eigen::Index>(uv.size() / 2), 2);
    std::memcpy(out.corner_uv.data(), uv.data(), uv.size() * sizeof(float));
  }
  return out;
}

}  // namespace mrf3d

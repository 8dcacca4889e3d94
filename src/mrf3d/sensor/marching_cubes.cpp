#include "mrf3d/sensor/marching_cubes.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "mrf3d/sensor/marching_cubes_tables.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

// Vertex candidates of one z layer: the crossed edges owned by its samples (+x, +y and +z edges), row by row.
struct Layer {
  std::vector<std::int32_t> row_start;  // ny+1 offsets into keys; row j owns keys[row_start[j], row_start[j+1])
  std::vector<std::int32_t> keys;       // i·3 + axis per vertex, increasing within a row
  std::vector<float> positions;         // 3 per vertex, world frame
  std::vector<float> normals;           // 3 per vertex, unit
  std::vector<std::uint8_t> colors;     // 3 per vertex when the grid has colours
};

// Uniform access to float or fixed-point grids.
class Grid {
 public:
  explicit Grid(const SdfGridView& g) : g_(g) {
    if (g.dims.minCoeff() < 0) throw Error("marching cubes: grid dims must not be negative");
    if ((g.values_f32 == nullptr) == (g.values_i16 == nullptr) && g.dims.prod() > 0)
      throw Error("marching cubes: exactly one of values_f32 / values_i16 must be set");
    if (!(g.spacing > 0) || !std::isfinite(g.spacing)) throw Error("marching cubes: spacing must be positive");
    if (!g.first_sample.allFinite()) throw Error("marching cubes: first_sample must be finite");
    if (g.bricks != nullptr && g.brick_size <= 0) throw Error("marching cubes: bricks given without a brick size");
    nx_ = g.dims.x();
    ny_ = g.dims.y();
    nz_ = g.dims.z();
    if (g.bricks != nullptr) {
      bs_ = g.brick_size;
      nbx_ = (nx_ + bs_ - 1) / bs_;
      nby_ = (ny_ + bs_ - 1) / bs_;
    }
  }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) + static_cast<std::size_t>(nx_) * (j + static_cast<std::size_t>(ny_) * k);
  }
  float value(std::size_t n) const {
    return g_.values_f32 != nullptr ? g_.values_f32[n] : static_cast<float>(g_.values_i16[n]) * g_.i16_scale;
  }
  bool observed(std::size_t n) const {
    if (g_.weights != nullptr && g_.weights[n] == 0) return false;
    return g_.values_f32 == nullptr || std::isfinite(g_.values_f32[n]);
  }
  // True when the brick holding sample (i, j, k) may contain observed samples.
  bool brick_observed(int i, int j, int k) const {
    if (g_.bricks == nullptr) return true;
    return g_.bricks[static_cast<std::size_t>(i / bs_) +
                     static_cast<std::size_t>(nbx_) * (j / bs_ + static_cast<std::size_t>(nby_) * (k / bs_))] != 0;
  }
  // Calls f(i0, i1) for the spans of row (j, k) that lie in possibly observed bricks.
  template <class F>
  void for_each_span(int j, int k, F&& f) const {
    if (g_.bricks == nullptr) {
      f(0, nx_);
      return;
    }
    for (int bi = 0; bi < nbx_; ++bi) {
      const int i0 = bi * bs_;
      if (brick_observed(i0, j, k)) f(i0, std::min(nx_, i0 + bs_));
    }
  }
  // Central-difference gradient (one-sided at unobserved neighbours or the border).
  Eigen::Vector3f gradient(int i, int j, int k) const {
    const int c[3] = {i, j, k};
    const int n[3] = {nx_, ny_, nz_};
    const std::size_t centre = index(i, j, k);
    const float fc = value(centre);
    Eigen::Vector3f g;
    for (int a = 0; a < 3; ++a) {
      int lo[3] = {i, j, k};
      int hi[3] = {i, j, k};
      lo[a] = c[a] - 1;
      hi[a] = c[a] + 1;
      bool has_lo = lo[a] >= 0 && observed(index(lo[0], lo[1], lo[2]));
      bool has_hi = hi[a] < n[a] && observed(index(hi[0], hi[1], hi[2]));
      const float flo = has_lo ? value(index(lo[0], lo[1], lo[2])) : fc;
      const float fhi = has_hi ? value(index(hi[0], hi[1], hi[2])) : fc;
      const float span = static_cast<float>((has_lo ? 1 : 0) + (has_hi ? 1 : 0));
      g[a] = span > 0 ? (fhi - flo) / span : 0.0f;
    }
    return g;
  }
  const SdfGridView& view() const { return g_; }

 private:
  const SdfGridView& g_;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  int bs_ = 1, nbx_ = 1, nby_ = 1;
};

// Pass 1: the vertex candidates of layer k.
void build_layer(const Grid& grid, int k, Layer& layer) {
  const SdfGridView& g = grid.view();
  const int n[3] = {grid.nx(), grid.ny(), grid.nz()};
  layer.row_start.assign(static_cast<std::size_t>(n[1]) + 1, 0);
  for (int j = 0; j < n[1]; ++j) {
    layer.row_start[j] = static_cast<std::int32_t>(layer.keys.size());
    grid.for_each_span(j, k, [&](int i0, int i1) {
      for (int i = i0; i < i1; ++i) {
        const std::size_t s0 = grid.index(i, j, k);
        if (!grid.observed(s0)) continue;
        const float f0 = grid.value(s0);
        const int c0[3] = {i, j, k};
        for (int a = 0; a < 3; ++a) {
          int c1[3] = {i, j, k};
          c1[a] += 1;
          if (c1[a] >= n[a]) continue;
          const std::size_t s1 = grid.index(c1[0], c1[1], c1[2]);
          if (!grid.observed(s1)) continue;
          const float f1 = grid.value(s1);
          if ((f0 < 0) == (f1 < 0)) continue;
          if (g.max_edge_jump > 0 && std::abs(f0 - f1) > g.max_edge_jump) continue;  // cubes skip it too
          const float t = f0 / (f0 - f1);                                            // signs differ, so f0 != f1
          for (int d = 0; d < 3; ++d)
            layer.positions.push_back(g.first_sample[d] +
                                      g.spacing * (static_cast<float>(c0[d]) + (d == a ? t : 0.0f)));
          Eigen::Vector3f nrm = (1 - t) * grid.gradient(i, j, k) + t * grid.gradient(c1[0], c1[1], c1[2]);
          const float len = nrm.norm();
          if (len > 0 && std::isfinite(len)) {
            nrm /= len;
          } else {
            nrm = Eigen::Vector3f::Zero();
            nrm[a] = f1 > f0 ? 1.0f : -1.0f;
          }
          layer.normals.insert(layer.normals.end(), {nrm.x(), nrm.y(), nrm.z()});
          if (g.colors != nullptr)
            for (int ch = 0; ch < 3; ++ch)
              layer.colors.push_back(
                  static_cast<std::uint8_t>(std::lround((1 - t) * g.colors[3 * s0 + ch] + t * g.colors[3 * s1 + ch])));
          layer.keys.push_back(i * 3 + a);
        }
      }
    });
  }
  layer.row_start[n[1]] = static_cast<std::int32_t>(layer.keys.size());
  if (layer.keys.size() > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max() / 4))
    throw Error("marching cubes: too many vertices in layer " + std::to_string(k));
}

std::vector<Layer> build_layers(const Grid& grid) {
  std::vector<Layer> layers(static_cast<std::size_t>(std::max(grid.nz(), 0)));
  tbb::parallel_for(0, grid.nz(), [&](int k) { build_layer(grid, k, layers[k]); });
  return layers;
}

// Global vertex index of layer-local vertex offsets: offsets[k] = vertices in layers < k.
std::vector<std::int64_t> layer_offsets(const std::vector<Layer>& layers) {
  std::vector<std::int64_t> offsets(layers.size() + 1, 0);
  for (std::size_t k = 0; k < layers.size(); ++k) offsets[k + 1] = offsets[k] + layers[k].keys.size();
  if (offsets.back() > std::numeric_limits<std::int32_t>::max()) throw Error("marching cubes: more than 2^31 vertices");
  return offsets;
}

// Pass 2: triangles of cube layer k (cubes between sample layers k and k+1), in global vertex indices.
void build_triangles(const Grid& grid, const std::vector<Layer>& layers, const std::vector<std::int64_t>& offsets,
                     int k, std::vector<std::int32_t>& tris) {
  auto lookup = [&](int i, int j, int kk, int axis) -> std::int32_t {
    const Layer& layer = layers[kk];
    const auto first = layer.keys.begin() + layer.row_start[j];
    const auto last = layer.keys.begin() + layer.row_start[j + 1];
    const std::int32_t key = i * 3 + axis;
    const auto it = std::lower_bound(first, last, key);
    if (it == last || *it != key) throw Error("marching cubes: internal error (edge vertex missing)");
    return static_cast<std::int32_t>(offsets[kk] + (it - layer.keys.begin()));
  };
  for (int j = 0; j + 1 < grid.ny(); ++j) {
    grid.for_each_span(j, k, [&](int i0, int i1) {
      for (int i = i0; i < std::min(i1, grid.nx() - 1); ++i) {
        int cube = 0;
        bool complete = true;
        for (int c = 0; c < 8 && complete; ++c) {
          const auto& o = mc::kCornerOffset[c];
          const std::size_t s = grid.index(i + o[0], j + o[1], k + o[2]);
          if (!grid.observed(s)) {
            complete = false;
          } else if (grid.value(s) < 0) {
            cube |= 1 << c;
          }
        }
        if (!complete || cube == 0 || cube == 255) continue;
        const std::uint16_t edges = mc::kEdgeTable[cube];
        if (grid.view().max_edge_jump > 0) {
          bool skirt = false;
          for (int e = 0; e < 12 && !skirt; ++e)
            if (edges & (1u << e)) {
              const auto& s = mc::kEdgeStart[e];
              const std::size_t a = grid.index(i + s[0], j + s[1], k + s[2]);
              int b[3] = {i + s[0], j + s[1], k + s[2]};
              b[s[3]] += 1;
              skirt = std::abs(grid.value(a) - grid.value(grid.index(b[0], b[1], b[2]))) > grid.view().max_edge_jump;
            }
          if (skirt) continue;
        }
        std::int32_t vertex[12];
        for (int e = 0; e < 12; ++e)
          if (edges & (1u << e)) {
            const auto& s = mc::kEdgeStart[e];
            vertex[e] = lookup(i + s[0], j + s[1], k + s[2], s[3]);
          }
        const std::int8_t* t = mc::kTriTable[cube];
        for (int q = 0; t[q] >= 0; q += 3)  // the table's winding is clockwise from outside: swap two corners
          tris.insert(tris.end(), {vertex[t[q]], vertex[t[q + 2]], vertex[t[q + 1]]});
      }
    });
  }
}

template <class T>
void gather_rows(const std::vector<Layer>& layers, const std::vector<std::int64_t>& offsets,
                 std::vector<T> Layer::*member, int width, T* out) {
  tbb::parallel_for(std::size_t{0}, layers.size(), [&](std::size_t k) {
    const std::vector<T>& src = layers[k].*member;
    std::copy(src.begin(), src.end(), out + offsets[k] * width);
  });
}

}  // namespace

TriangleMesh marching_cubes(const SdfGridView& view) {
  const Grid grid(view);
  if (grid.nx() < 2 || grid.ny() < 2 || grid.nz() < 2) return {};
  const std::vector<Layer> layers = build_layers(grid);
  const std::vector<std::int64_t> offsets = layer_offsets(layers);

  std::vector<std::vector<std::int32_t>> tris(static_cast<std::size_t>(grid.nz() - 1));
  tbb::parallel_for(0, grid.nz() - 1, [&](int k) { build_triangles(grid, layers, offsets, k, tris[k]); });
  std::vector<std::int64_t> tri_offsets(tris.size() + 1, 0);
  for (std::size_t k = 0; k < tris.size(); ++k) tri_offsets[k + 1] = tri_offsets[k] + tris[k].size() / 3;
  if (tri_offsets.back() > std::numeric_limits<std::int32_t>::max())
    throw Error("marching cubes: more than 2^31 triangles");

  // Keep only vertices used by a triangle (edges between observed samples at the border of the observed region
  // have no complete cube around them).
  const std::int64_t num_candidates = offsets.back();
  std::vector<std::int32_t> remap(static_cast<std::size_t>(num_candidates), 0);
  for (const auto& layer_tris : tris)
    for (std::int32_t v : layer_tris) remap[v] = 1;
  std::int32_t num_vertices = 0;
  for (auto& r : remap) r = r ? num_vertices++ : -1;

  Triangles3i triangles(tri_offsets.back(), 3);
  tbb::parallel_for(std::size_t{0}, tris.size(), [&](std::size_t k) {
    std::int32_t* out = triangles.data() + tri_offsets[k] * 3;
    for (std::size_t q = 0; q < tris[k].size(); ++q) out[q] = remap[tris[k][q]];
  });

  Points3f vertices(num_vertices, 3), normals(num_vertices, 3);
  Colors3u8 colors(view.colors != nullptr ? num_vertices : 0, 3);
  tbb::parallel_for(std::size_t{0}, layers.size(), [&](std::size_t k) {
    const Layer& layer = layers[k];
    for (std::size_t v = 0; v < layer.keys.size(); ++v) {
      const std::int32_t dst = remap[offsets[k] + v];
      if (dst < 0) continue;
      for (int d = 0; d < 3; ++d) {
        vertices(dst, d) = layer.positions[3 * v + d];
        normals(dst, d) = layer.normals[3 * v + d];
        if (view.colors != nullptr) colors(dst, d) = layer.colors[3 * v + d];
      }
    }
  });
  TriangleMesh mesh(std::move(vertices), std::move(triangles));
  mesh.set_vertex_normals(std::move(normals));
  if (view.colors != nullptr) mesh.set_vertex_colors(std::move(colors));
  return mesh;
}

PointCloud extract_zero_crossings(const SdfGridView& view) {
  const Grid grid(view);
  const std::vector<Layer> layers = build_layers(grid);
  const std::vector<std::int64_t> offsets = layer_offsets(layers);
  const Eigen::Index n = offsets.back();
  Points3f points(n, 3), normals(n, 3);
  gather_rows(layers, offsets, &Layer::positions, 3, points.data());
  gather_rows(layers, offsets, &Layer::normals, 3, normals.data());
  PointCloud cloud(std::move(points));
  cloud.set_normals(std::move(normals));
  if (view.colors != nullptr) {
    Colors3u8 colors(n, 3);
    gather_rows(layers, offsets, &Layer::colors, 3, colors.data());
    cloud.set_colors(std::move(colors));
  }
  return cloud;
}

}  // namespace mrf3d

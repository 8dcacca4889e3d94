#include "mrf3d/garment/compute_garment_feature.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

void validate_layout(const GarmentCodeLayout& l) {
  if (l.layers < 1 || l.layers > 1024 || l.rings < 1 || l.rings > 1024 || l.sectors < 1 || l.sectors > 1024)
    throw Error("garment code: layers, rings and sectors must be in [1, 1024], got " + std::to_string(l.layers) +
                " × " + std::to_string(l.rings) + " × " + std::to_string(l.sectors));
}

GarmentCode rotate_sectors(const GarmentCode& code, const GarmentCodeLayout& l, int shift) {
  const int wps = l.words_per_sector(), words = l.words();
  if (static_cast<int>(code.size()) != words)
    throw Error("garment code: has " + std::to_string(code.size()) + " words, the layout needs " +
                std::to_string(words));
  const int s = ((shift % l.sectors) + l.sectors) % l.sectors;
  GarmentCode out(code.size());
  for (int w = 0; w < words; ++w) out[(w + s * wps) % words] = code[w];
  return out;
}

namespace {

void check_options(const GarmentFeatureOptions& o) {
  validate_layout(o.layout);
  if (o.inside_rays < 1 || o.inside_rays > 256)
    throw Error("garment feature: inside_rays must be in [1, 256], got " + std::to_string(o.inside_rays));
  if (o.mesh_samples < 100) throw Error("garment feature: mesh_samples must be at least 100");
}

// The cylinder of Algorithm 3 from surface points in the garment frame (lines 2–5).
GarmentFeature cylinder_of(const Points3f& p, const GarmentCodeLayout& l) {
  GarmentFeature f;
  if (p.rows() == 0) throw Error("garment feature: no surface point");
  f.top = p.col(2).maxCoeff();
  f.bottom = p.col(2).minCoeff();
  const float height = f.top - f.bottom;
  if (!(height > 1e-4f)) throw Error("garment feature: the surface has no height");
  const float top_layer = f.top - height / static_cast<float>(l.layers);
  Eigen::Vector2d sum(0, 0);
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    if (p(i, 2) >= top_layer) {
      sum += Eigen::Vector2d(p(i, 0), p(i, 1));
      ++n;
    }
  f.axis = (sum / static_cast<double>(std::max<Eigen::Index>(n, 1))).cast<float>();
  f.radius = (p.leftCols<2>().rowwise() - f.axis.transpose()).rowwise().norm().maxCoeff();
  if (!(f.radius > 1e-4f)) throw Error("garment feature: the surface has no horizontal extent");
  f.code.assign(static_cast<std::size_t>(l.words()), 0);
  return f;
}

// Centre of cell (layer, ring, sector) in the garment frame.
Eigen::Vector3f cell_centre(const GarmentFeature& f, const GarmentCodeLayout& l, int layer, int ring, int sector) {
  const float rho = (static_cast<float>(ring) + 0.5f) * f.radius / static_cast<float>(l.rings);
  const float phi =
      (static_cast<float>(sector) + 0.5f) * 2.0f * std::numbers::pi_v<float> / static_cast<float>(l.sectors);
  const float z = f.top - (static_cast<float>(layer) + 0.5f) * (f.top - f.bottom) / static_cast<float>(l.layers);
  return {f.axis.x() + rho * std::cos(phi), f.axis.y() + rho * std::sin(phi), z};
}

Eigen::Vector3f ray_direction(int k, int rays) {
  const float a = 2.0f * std::numbers::pi_v<float> * static_cast<float>(k) / static_cast<float>(rays);
  return {std::cos(a), std::sin(a), 0.0f};
}

void finish(GarmentFeature& f) {
  f.inside_cells = 0;
  for (const std::uint64_t w : f.code) f.inside_cells += std::popcount(w);
}

}  // namespace

GarmentFeature compute_mesh_feature(const TriangleMesh& mesh, const GarmentFeatureOptions& options) {
  check_options(options);
  if (mesh.empty()) throw Error("garment feature: the mesh has no triangles");
  Rng rng(0x6761726d);  // fixed: the feature of a mesh is a function of the mesh
  const Points3f samples = sample_surface(mesh, options.mesh_samples, rng);
  GarmentFeature f = cylinder_of(samples, options.layout);
  const GarmentCodeLayout& l = options.layout;
  const int cells = l.bits(), rays = options.inside_rays;
  Points3f origins(static_cast<Eigen::Index>(cells) * rays, 3), directions(origins.rows(), 3);
  for (int layer = 0, c = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring)
      for (int sector = 0; sector < l.sectors; ++sector, ++c) {
        const Eigen::Vector3f centre = cell_centre(f, l, layer, ring, sector);
        for (int k = 0; k < rays; ++k) {
          origins.row(static_cast<Eigen::Index>(c) * rays + k) = centre.transpose();
          directions.row(static_cast<Eigen::Index>(c) * rays + k) = ray_direction(k, rays).transpose();
        }
      }
  const RaycastingScene scene(mesh);
  const Eigen::VectorXf hit = scene.cast_rays(origins, directions);
  for (int layer = 0, c = 0; layer < l.layers; ++layer)
    for (int ring = 0; ring < l.rings; ++ring)
      for (int sector = 0; sector < l.sectors; ++sector, ++c) {
        bool inside = true;
        for (int k = 0; k < rays && inside; ++k) inside = std::isfinite(hit[static_cast<Eigen::Index>(c) * rays + k]);
        if (inside) f.code[l.word(layer, ring, sector)] |= std::uint64_t{1} << l.bit(layer, ring);
      }
  finish(f);
  return f;
}

namespace {

// Algorithm 3, lines 6–14 on a TSDF: the bits of `f`'s cells. `observed(i, j, k)` is weight > 0 and `solid(i, j, k)`
// is tsdf ≤ 0 at an in-volume voxel; the reference passes the checked accessors, the fast path raw array reads
// (the same tests, so the same bits). A ray samples world + s[n]·dir for the steps s[n] = step, 2·step, … (summed
// in float) up to `reach`; after sample n (inside the volume at voxel u, not blocking) it goes on at sample
// `next(world, dir, s, n, u)`: n + 1 in the reference; the fast path jumps over samples it proves to lie inside the
// volume and unobserved.
template <class Observed, class Solid, class Next>
void fill_volume_cells(const TsdfVolumeOptions& vo, const Eigen::Matrix3f& r, const Eigen::Vector3f& t,
                       const GarmentFeatureOptions& options, const Observed& observed, const Solid& solid,
                       const Next& next, GarmentFeature& f) {
  const Eigen::Matrix3f g2w_r = r.transpose();
  const Eigen::Vector3f g2w_t = -(g2w_r * t);
  const float inv_voxel = 1.0f / vo.voxel_size;
  // Voxel holding world point q, or false outside the volume.
  auto voxel_of = [&](const Eigen::Vector3f& q, Eigen::Vector3i& ijk) {
    const Eigen::Vector3f g = (q - vo.origin) * inv_voxel;
    for (int a = 0; a < 3; ++a) {
      if (!(g[a] >= 0) || g[a] >= static_cast<float>(vo.dims[a])) return false;
      ijk[a] = static_cast<int>(g[a]);
    }
    return true;
  };
  const GarmentCodeLayout& l = options.layout;
  const int rays = options.inside_rays;
  const float step = 0.75f * vo.voxel_size;
  const float reach = 2.0f * f.radius + 2.0f * vo.voxel_size;
  std::vector<float> steps;  // the ray's sample distances, as the loop `for (s = step; s <= reach; s += step)`
  for (float s = step; s <= reach; s += step) steps.push_back(s);
  const std::size_t num_steps = steps.size();
  // Bits are written per layer; layers own disjoint bits but may share words, so each task fills its own copy.
  std::vector<GarmentCode> per_layer(static_cast<std::size_t>(l.layers), GarmentCode(f.code.size(), 0));
  tbb::parallel_for(0, l.layers, [&](int layer) {
    for (int ring = 0; ring < l.rings; ++ring)
      for (int sector = 0; sector < l.sectors; ++sector) {
        const Eigen::Vector3f centre = cell_centre(f, l, layer, ring, sector);
        const Eigen::Vector3f world = g2w_r * centre + g2w_t;
        Eigen::Vector3i v;
        bool inside;
        if (!voxel_of(world, v)) {
          inside = false;
        } else if (observed(v.x(), v.y(), v.z())) {
          inside = solid(v.x(), v.y(), v.z());  // the seed's test on an observed voxel
        } else {
          // Unobserved: inside when every horizontal ray meets an observed voxel with SDF ≤ 0 (the surface's
          // inner side) before it leaves the cylinder. Start with the ray pointing away from the axis.
          const float out = std::atan2(centre.y() - f.axis.y(), centre.x() - f.axis.x());
          const int k0 = static_cast<int>(std::lround(out / (2 * std::numbers::pi_v<float>)*rays));
          inside = true;
          for (int kk = 0; kk < rays && inside; ++kk) {
            const Eigen::Vector3f dir = g2w_r * ray_direction(((k0 + kk) % rays + rays) % rays, rays);
            bool blocked = false;
            for (std::size_t n = 0; n < num_steps;) {
              Eigen::Vector3i u;
              if (!voxel_of(world + steps[n] * dir, u)) break;  // left the volume: not blocked
              blocked = observed(u.x(), u.y(), u.z()) && solid(u.x(), u.y(), u.z());
              if (blocked) break;
              n = next(world, dir, steps, n, u);
            }
            inside = blocked;
          }
        }
        if (inside)
          per_layer[static_cast<std::size_t>(layer)][l.word(layer, ring, sector)] |= std::uint64_t{1}
                                                                                     << l.bit(layer, ring);
      }
  });
  for (const GarmentCode& c : per_layer)
    for (std::size_t w = 0; w < c.size(); ++w) f.code[w] |= c[w];
  finish(f);
}

}  // namespace

GarmentFeature compute_volume_feature_reference(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment,
                                                const GarmentFeatureOptions& options) {
  check_options(options);
  const PointCloud cloud = volume.extract_point_cloud();
  if (cloud.empty()) throw Error("garment feature: the TSDF volume holds no surface");
  const Eigen::Matrix3f r = world_to_garment.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = world_to_garment.topRightCorner<3, 1>().cast<float>();
  Points3f p = (cloud.points() * r.transpose()).rowwise() + t.transpose();
  GarmentFeature f = cylinder_of(p, options.layout);
  fill_volume_cells(
      volume.options(), r, t, options, [&](int i, int j, int k) { return volume.weight(i, j, k) > 0; },
      [&](int i, int j, int k) { return volume.tsdf(i, j, k) <= 0; },
      [](const Eigen::Vector3f&, const Eigen::Vector3f&, const std::vector<float>&, std::size_t n,
         const Eigen::Vector3i&) { return n + 1; },
      f);
  return f;
}

namespace {

// One zero crossing in the garment frame, with its place in extract_point_cloud()'s order.
struct SurfacePoint {
  std::uint64_t key;  // 3 · (flat index of the owning voxel) + edge axis: the cloud's order
  float x, y, z;      // garment frame
};

// Per voxel of a row of `len` voxels (stored tsdf `t`, weight `w`), bit a set when its +a edge joins two observed
// voxels of opposite sign (value < 0 versus ≥ 0: the stored int16's sign is the value's). `last_has_x`: the last
// voxel has a +x neighbour; `dy`, `dz`: strides to the +y / +z neighbour rows, 0 where there is none. Branch-free
// over restrict pointers, so it vectorises.
void edge_bits(const std::int16_t* __restrict t, const std::uint16_t* __restrict w, int len, bool last_has_x,
               std::size_t dy, std::size_t dz, std::uint8_t* __restrict m) {
  const int lx = last_has_x ? len : len - 1;
  for (int i = 0; i < lx; ++i)
    m[i] = static_cast<std::uint8_t>((w[i] != 0) & (w[i + 1] != 0) & ((t[i] ^ t[i + 1]) < 0));
  if (lx < len) m[lx] = 0;
  const std::size_t d[2] = {dy, dz};
  for (int a = 0; a < 2; ++a) {
    if (d[a] == 0) continue;
    const std::int16_t* __restrict t1 = t + d[a];
    const std::uint16_t* __restrict w1 = w + d[a];
    const int shift = a + 1;
    for (int i = 0; i < len; ++i)
      m[i] = static_cast<std::uint8_t>(m[i] | (((w[i] != 0) & (w1[i] != 0) & ((t[i] ^ t1[i]) < 0)) << shift));
  }
}

// The cylinder's inputs from the volume's zero crossings, computed as extract_point_cloud() + the reference's
// transform would give them (the same edges, the same float arithmetic), but only positions, only inside updated
// bricks, in parallel over bricks. Lines 2–5 of Algorithm 3 then run on these points exactly as cylinder_of does.
GarmentFeature cylinder_of_volume(const TsdfVolume& volume, const Eigen::Matrix3f& r, const Eigen::Vector3f& t,
                                  const GarmentCodeLayout& l) {
  const TsdfVolumeOptions& vo = volume.options();
  const std::int16_t* tsdf = volume.tsdf_data().data();
  const std::uint16_t* weight = volume.weight_data().data();
  const std::span<const std::uint8_t> mask = volume.brick_mask();
  const Eigen::Vector3i bd = volume.brick_dims();
  constexpr int kB = TsdfVolume::kBrickSize;
  const int nx = vo.dims.x(), ny = vo.dims.y(), nz = vo.dims.z();
  const std::size_t stride[3] = {1, static_cast<std::size_t>(nx), static_cast<std::size_t>(nx) * ny};
  // As TsdfVolume's grid view for marching cubes: sample positions, fixed-point scale and the skirt threshold.
  const Eigen::Vector3f first = vo.origin + Eigen::Vector3f::Constant(0.5f * vo.voxel_size);
  const float spacing = vo.voxel_size;
  const float scale = 1.0f / TsdfVolume::kTsdfScale;
  constexpr float kMaxEdgeJump = 1.5f;

  // Runs of updated bricks along x (the voxel rows of a run are contiguous in memory): {first brick, brick count}.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> runs;
  for (std::size_t b = 0; b < mask.size(); ++b) {
    if (!mask[b]) continue;
    if (!runs.empty() && runs.back().first + runs.back().second == b && b % bd.x() != 0) {
      ++runs.back().second;
    } else {
      runs.emplace_back(static_cast<std::uint32_t>(b), 1);
    }
  }
  tbb::enumerable_thread_specific<std::vector<SurfacePoint>> found;
  tbb::enumerable_thread_specific<std::vector<std::uint8_t>> edges;  // per-row edge bits (scratch)
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, runs.size(), 4), [&](const auto& range) {
    std::vector<SurfacePoint>& out = found.local();
    for (std::size_t q = range.begin(); q != range.end(); ++q) {
      const std::size_t b = runs[q].first;
      const int i0 = static_cast<int>(b % bd.x()) * kB;
      const int j0 = static_cast<int>((b / bd.x()) % bd.y()) * kB;
      const int k0 = static_cast<int>(b / (static_cast<std::size_t>(bd.x()) * bd.y())) * kB;
      const int i1 = std::min(i0 + kB * static_cast<int>(runs[q].second), nx);
      const int j1 = std::min(j0 + kB, ny), k1 = std::min(k0 + kB, nz);
      std::vector<std::uint8_t>& m = edges.local();
      m.resize(static_cast<std::size_t>(i1 - i0));
      const int len = i1 - i0;
      for (int k = k0; k < k1; ++k)
        for (int j = j0; j < j1; ++j) {
          const std::size_t row = static_cast<std::size_t>(nx) * (j + static_cast<std::size_t>(ny) * k) + i0;
          // The rows two slices up are read soon (as +z neighbours, then as rows): ask for them now, since at
          // fine resolutions the volume is far larger than the caches and slices lie nx·ny voxels apart.
          if (k + 2 < nz)
            for (int ii = 0; ii < len; ii += 32) {
              __builtin_prefetch(tsdf + row + 2 * stride[2] + ii);
              __builtin_prefetch(weight + row + 2 * stride[2] + ii);
            }
          // Per voxel of the row, a bit per axis whose edge joins two observed voxels of opposite sign (value < 0
          // versus ≥ 0; the sign of the stored int16 is the sign of the value). Branch-free, so it vectorises.
          edge_bits(tsdf + row, weight + row, len, i1 < nx, j + 1 < ny ? stride[1] : 0, k + 1 < nz ? stride[2] : 0,
                    m.data());
          for (int ii = 0; ii < len; ++ii) {
            if (m[ii] == 0) continue;
            const int i = i0 + ii;
            const std::size_t s0 = row + ii;
            const int c0[3] = {i, j, k};
            for (int a = 0; a < 3; ++a) {
              if (!(m[ii] & (1u << a))) continue;
              const std::size_t s1 = s0 + stride[a];
              const float f0 = static_cast<float>(tsdf[s0]) * scale, f1 = static_cast<float>(tsdf[s1]) * scale;
              if (std::abs(f0 - f1) > kMaxEdgeJump) continue;  // a silhouette skirt, skipped by the extraction
              const float tt = f0 / (f0 - f1);
              float w[3];
              for (int d = 0; d < 3; ++d)
                w[d] = first[d] + spacing * (static_cast<float>(c0[d]) + (d == a ? tt : 0.0f));
              // Eigen's (points · rᵀ) row by row: x·r(d,0) + (y·r(d,1) + z·r(d,2)), then + t.
              float g[3];
              for (int d = 0; d < 3; ++d) g[d] = (w[0] * r(d, 0) + (w[1] * r(d, 1) + w[2] * r(d, 2))) + t[d];
              out.push_back({3 * s0 + static_cast<std::uint64_t>(a), g[0], g[1], g[2]});
            }
          }
        }
    }
  });
  std::size_t total = 0;
  for (const auto& v : found) total += v.size();
  if (total == 0) throw Error("garment feature: the TSDF volume holds no surface");

  GarmentFeature f;
  f.top = -std::numeric_limits<float>::infinity();
  f.bottom = std::numeric_limits<float>::infinity();
  for (const auto& v : found)
    for (const SurfacePoint& p : v) {
      f.top = std::max(f.top, p.z);
      f.bottom = std::min(f.bottom, p.z);
    }
  const float height = f.top - f.bottom;
  if (!(height > 1e-4f)) throw Error("garment feature: the surface has no height");
  const float top_layer = f.top - height / static_cast<float>(l.layers);
  // The mean of the top layer, summed in the cloud's order (double sums depend on the order).
  std::vector<SurfacePoint> top;
  for (const auto& v : found)
    for (const SurfacePoint& p : v)
      if (p.z >= top_layer) top.push_back(p);
  std::sort(top.begin(), top.end(), [](const SurfacePoint& a, const SurfacePoint& b) { return a.key < b.key; });
  double sx = 0, sy = 0;
  for (const SurfacePoint& p : top) {
    sx += static_cast<double>(p.x);
    sy += static_cast<double>(p.y);
  }
  const double count = static_cast<double>(std::max<std::size_t>(top.size(), 1));
  f.axis = Eigen::Vector2f(static_cast<float>(sx / count), static_cast<float>(sy / count));
  // max ‖(x, y) − axis‖ = sqrt(max of the squared norms): sqrt is correctly rounded and monotone.
  float r2 = 0;
  for (const auto& v : found)
    for (const SurfacePoint& p : v) {
      const float dx = p.x - f.axis.x(), dy = p.y - f.axis.y();
      r2 = std::max(r2, dx * dx + dy * dy);
    }
  f.radius = std::sqrt(r2);
  if (!(f.radius > 1e-4f)) throw Error("garment feature: the surface has no horizontal extent");
  f.code.assign(static_cast<std::size_t>(l.words()), 0);
  return f;
}

}  // namespace

GarmentFeature compute_volume_feature(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment,
                                      const GarmentFeatureOptions& options) {
  check_options(options);
  const Eigen::Matrix3f r = world_to_garment.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = world_to_garment.topRightCorner<3, 1>().cast<float>();
  GarmentFeature f = cylinder_of_volume(volume, r, t, options.layout);
  const TsdfVolumeOptions& vo = volume.options();
  const std::int16_t* tsdf = volume.tsdf_data().data();
  const std::uint16_t* weight = volume.weight_data().data();
  const std::size_t nx = static_cast<std::size_t>(vo.dims.x()), nxy = nx * static_cast<std::size_t>(vo.dims.y());
  auto at = [=](int i, int j, int k) { return static_cast<std::size_t>(i) + nx * j + nxy * k; };
  // Observed: the brick was updated (the 16 KB brick mask stays in cache; most ray samples lie in free space
  // whose bricks never were) and then the voxel's weight.
  const std::uint8_t* mask = volume.brick_mask().data();
  constexpr int kShift = std::countr_zero(static_cast<unsigned>(TsdfVolume::kBrickSize));
  static_assert(TsdfVolume::kBrickSize == 1 << kShift);
  const std::size_t bx = static_cast<std::size_t>(volume.brick_dims().x());
  const std::size_t bxy = bx * static_cast<std::size_t>(volume.brick_dims().y());
  // After sample n at voxel u in a never-updated brick (every voxel unobserved, so no sample there blocks), the
  // ray's exit from that brick shrunk by kMargin voxels bounds the following samples that lie in it too (the brick
  // is convex; float rounding of a sample's grid position stays below 1e-3 voxels up to 4096 voxels, far under the
  // margin): those are skipped.
  const Eigen::Vector3f hi_grid = vo.dims.cast<float>();
  const float inv_voxel = 1.0f / vo.voxel_size;
  constexpr float kMargin = 1.0f / 32;
  auto next_free_brick = [&](const Eigen::Vector3f& world, const Eigen::Vector3f& dir, const std::vector<float>& s,
                             std::size_t n, const Eigen::Vector3i& u) {
    if (mask[static_cast<std::size_t>(u.x() >> kShift) + bx * (u.y() >> kShift) + bxy * (u.z() >> kShift)] != 0)
      return n + 1;
    const Eigen::Vector3f g = (world + s[n] * dir - vo.origin) * inv_voxel;  // as the sample's voxel lookup
    float exit = std::numeric_limits<float>::infinity();  // ray parameter where it leaves the shrunk brick
    for (int a = 0; a < 3; ++a) {
      const int b = u[a] >> kShift;
      const float lo = static_cast<float>(b << kShift) + kMargin;
      const float hi = std::min(hi_grid[a], static_cast<float>((b + 1) << kShift)) - kMargin;
      if (!(g[a] >= lo && g[a] <= hi)) return n + 1;  // too near a brick face to be sure
      const float dg = dir[a] * inv_voxel;            // grid units per metre along the ray
      if (dg > 0) exit = std::min(exit, s[n] + (hi - g[a]) / dg);
      if (dg < 0) exit = std::min(exit, s[n] + (lo - g[a]) / dg);
    }
    std::size_t m = n + 1;  // samples before `exit` lie in the shrunk brick (the margin absorbs exit's rounding)
    while (m < s.size() && s[m] < exit) ++m;
    return m;
  };
  fill_volume_cells(
      vo, r, t, options,
      [&](int i, int j, int k) {
        return mask[static_cast<std::size_t>(i >> kShift) + bx * (j >> kShift) + bxy * (k >> kShift)] != 0 &&
               weight[at(i, j, k)] != 0;
      },
      [&](int i, int j, int k) { return tsdf[at(i, j, k)] <= 0; }, next_free_brick, f);
  return f;
}

}  // namespace mrf3d

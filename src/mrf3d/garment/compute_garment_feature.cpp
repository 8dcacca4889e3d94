#include "mrf3d/garment/compute_garment_feature.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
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

GarmentFeature compute_volume_feature(const TsdfVolume& volume, const Eigen::Matrix4d& world_to_garment,
                                      const GarmentFeatureOptions& options) {
  check_options(options);
  const PointCloud cloud = volume.extract_point_cloud();
  if (cloud.empty()) throw Error("garment feature: the TSDF volume holds no surface");
  const Eigen::Matrix3f r = world_to_garment.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = world_to_garment.topRightCorner<3, 1>().cast<float>();
  Points3f p = (cloud.points() * r.transpose()).rowwise() + t.transpose();
  GarmentFeature f = cylinder_of(p, options.layout);

  const auto& vo = volume.options();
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
        } else if (volume.weight(v.x(), v.y(), v.z()) > 0) {
          inside = volume.tsdf(v.x(), v.y(), v.z()) <= 0;  // the seed's test on an observed voxel
        } else {
          // Unobserved: inside when every horizontal ray meets an observed voxel with SDF ≤ 0 (the surface's
          // inner side) before it leaves the cylinder. Start with the ray pointing away from the axis.
          const float out = std::atan2(centre.y() - f.axis.y(), centre.x() - f.axis.x());
          const int k0 = static_cast<int>(std::lround(out / (2 * std::numbers::pi_v<float>)*rays));
          inside = true;
          for (int kk = 0; kk < rays && inside; ++kk) {
            const Eigen::Vector3f dir = g2w_r * ray_direction(((k0 + kk) % rays + rays) % rays, rays);
            bool blocked = false;
            for (float s = step; s <= reach && !blocked; s += step) {
              Eigen::Vector3i u;
              if (!voxel_of(world + s * dir, u)) break;
              blocked = volume.weight(u.x(), u.y(), u.z()) > 0 && volume.tsdf(u.x(), u.y(), u.z()) <= 0;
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
  return f;
}

}  // namespace mrf3d

#include "mrf3d/sensor/tsdf_volume.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "mrf3d/sensor/marching_cubes.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

constexpr int kB = TsdfVolume::kBrickSize;
constexpr int kCoarse = 8;  // bricks per coarse block edge

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

int ceil_div(int a, int b) { return (a + b - 1) / b; }

// Per-frame min/max pyramid of valid depths: level 0 holds 8×8-pixel tiles, each level above halves the tiles.
class DepthPyramid {
 public:
  DepthPyramid(const DepthImage& depth, float max_depth) {
    int tw = ceil_div(depth.width(), 8), th = ceil_div(depth.height(), 8);
    levels_.push_back({tw, th, std::vector<float>(static_cast<std::size_t>(tw) * th, kInf),
                       std::vector<float>(static_cast<std::size_t>(tw) * th, -kInf)});
    Level& l0 = levels_[0];
    tbb::parallel_for(0, th, [&](int ty) {
      for (int y = ty * 8; y < std::min(depth.height(), ty * 8 + 8); ++y) {
        const float* row = depth.row(y);
        for (int tx = 0; tx < tw; ++tx) {
          float lo = l0.lo[ty * tw + tx], hi = l0.hi[ty * tw + tx];
          for (int x = tx * 8; x < std::min(depth.width(), tx * 8 + 8); ++x) {
            const float d = row[x];
            if (d > 0 && d <= max_depth) {
              lo = std::min(lo, d);
              hi = std::max(hi, d);
            }
          }
          l0.lo[ty * tw + tx] = lo;
          l0.hi[ty * tw + tx] = hi;
        }
      }
    });
    while (levels_.back().w > 1 || levels_.back().h > 1) {
      const Level& below = levels_.back();
      Level up{ceil_div(below.w, 2), ceil_div(below.h, 2), {}, {}};
      up.lo.assign(static_cast<std::size_t>(up.w) * up.h, kInf);
      up.hi.assign(static_cast<std::size_t>(up.w) * up.h, -kInf);
      for (int y = 0; y < below.h; ++y)
        for (int x = 0; x < below.w; ++x) {
          const std::size_t s = static_cast<std::size_t>(y) * below.w + x;
          const std::size_t d = static_cast<std::size_t>(y / 2) * up.w + x / 2;
          up.lo[d] = std::min(up.lo[d], below.lo[s]);
          up.hi[d] = std::max(up.hi[d], below.hi[s]);
        }
      levels_.push_back(std::move(up));
    }
  }

  // Min and max valid depth over pixels [u0,u1]×[v0,v1] (inclusive; a superset of tiles is used).
  void range(int u0, int u1, int v0, int v1, float& lo, float& hi) const {
    int level = 0;
    while (level + 1 < static_cast<int>(levels_.size()) &&
           (((u1 >> (3 + level)) - (u0 >> (3 + level))) > 3 || ((v1 >> (3 + level)) - (v0 >> (3 + level))) > 3))
      ++level;
    const Level& l = levels_[level];
    lo = kInf;
    hi = -kInf;
    for (int ty = v0 >> (3 + level); ty <= std::min(l.h - 1, v1 >> (3 + level)); ++ty)
      for (int tx = u0 >> (3 + level); tx <= std::min(l.w - 1, u1 >> (3 + level)); ++tx) {
        lo = std::min(lo, l.lo[static_cast<std::size_t>(ty) * l.w + tx]);
        hi = std::max(hi, l.hi[static_cast<std::size_t>(ty) * l.w + tx]);
      }
  }

 private:
  static constexpr float kInf = std::numeric_limits<float>::infinity();
  struct Level {
    int w, h;               // tiles per row / column
    std::vector<float> lo;  // min valid depth per tile (+inf if none)
    std::vector<float> hi;  // max valid depth per tile (-inf if none)
  };
  std::vector<Level> levels_;  // level 0 = finest
};

// Everything the per-voxel update needs for one frame.
struct Frame {
  const float* depth;          // row-major depth in metres
  const std::uint8_t* color;   // RGB or null
  int width, height;           // image size
  float fx, fy, cx, cy;        // intrinsic
  float mu, inv_mu;            // truncation and its inverse
  float max_depth;             // valid depth limit
  Eigen::Vector3f c0;          // camera-space centre of voxel (0,0,0)
  Eigen::Vector3f ax, ay, az;  // camera-space step per voxel along x, y, z
};

Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& m, const char* what) {
  if (!m.allFinite()) throw InputError(what, "", "pose has non-finite entries");
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  if ((r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 || r.determinant() < 0 ||
      m.row(3).cwiseAbs().sum() != 1.0 || m(3, 3) != 1.0)
    throw InputError(what, "", "pose is not a rigid transform (rotation + translation)");
  Eigen::Matrix4d inv = Eigen::Matrix4d::Identity();
  inv.topLeftCorner<3, 3>() = r.transpose();
  inv.topRightCorner<3, 1>() = -r.transpose() * m.topRightCorner<3, 1>();
  return inv;
}

}  // namespace

TsdfVolume::TsdfVolume(const TsdfVolumeOptions& options) : options_(options) {
  const auto& o = options_;
  if (o.dims.minCoeff() <= 0)
    throw Error("TSDF volume: dims must be positive, got " + std::to_string(o.dims.x()) + "x" +
                std::to_string(o.dims.y()) + "x" + std::to_string(o.dims.z()));
  if (!(o.voxel_size > 0) || !std::isfinite(o.voxel_size)) throw Error("TSDF volume: voxel_size must be positive");
  if (!(o.truncation > 0) || !std::isfinite(o.truncation)) throw Error("TSDF volume: truncation must be positive");
  if (!(o.max_depth > 0)) throw Error("TSDF volume: max_depth must be positive");
  if (!o.origin.allFinite()) throw Error("TSDF volume: origin must be finite");
  if (!(o.max_weight >= 1.0f && o.max_weight <= 4095.0f))
    throw Error("TSDF volume: max_weight must be in [1, 4095], got " + std::to_string(o.max_weight));
  const double n = static_cast<double>(o.dims.x()) * o.dims.y() * o.dims.z();
  if (n > 4294967296.0) throw Error("TSDF volume: more than 4 G voxels (" + std::to_string(n) + ")");
  tsdf_.assign(static_cast<std::size_t>(n), 0);
  weight_.assign(static_cast<std::size_t>(n), 0);
  bricks_dims_ = {ceil_div(o.dims.x(), kB), ceil_div(o.dims.y(), kB), ceil_div(o.dims.z(), kB)};
  bricks_.assign(static_cast<std::size_t>(bricks_dims_.prod()), 0);
  coarse_dims_ = {ceil_div(bricks_dims_.x(), kCoarse), ceil_div(bricks_dims_.y(), kCoarse),
                  ceil_div(bricks_dims_.z(), kCoarse)};
  coarse_.assign(static_cast<std::size_t>(coarse_dims_.prod()), 0);
}

std::size_t TsdfVolume::index(int i, int j, int k) const noexcept {
  return static_cast<std::size_t>(i) +
         static_cast<std::size_t>(options_.dims.x()) * (j + static_cast<std::size_t>(options_.dims.y()) * k);
}

void TsdfVolume::check_voxel(int i, int j, int k) const {
  const auto& d = options_.dims;
  if (i < 0 || j < 0 || k < 0 || i >= d.x() || j >= d.y() || k >= d.z())
    throw Error("TSDF volume: voxel (" + std::to_string(i) + ", " + std::to_string(j) + ", " + std::to_string(k) +
                ") is outside the volume");
}

float TsdfVolume::tsdf(int i, int j, int k) const {
  check_voxel(i, j, k);
  return static_cast<float>(tsdf_[index(i, j, k)]) / kTsdfScale;
}

float TsdfVolume::weight(int i, int j, int k) const {
  check_voxel(i, j, k);
  return static_cast<float>(weight_[index(i, j, k)]) / kWeightUnit;
}

void TsdfVolume::reset() {
  std::fill(tsdf_.begin(), tsdf_.end(), 0);
  std::fill(weight_.begin(), weight_.end(), 0);
  color_.clear();
  color_.shrink_to_fit();
  std::fill(bricks_.begin(), bricks_.end(), 0);
  std::fill(coarse_.begin(), coarse_.end(), 0);
}

void TsdfVolume::integrate(const DepthImage& depth, const PinholeCameraIntrinsic& intrinsic,
                           const Eigen::Matrix4d& camera_to_world, const ColorImage* color) {
  if (depth.width() != intrinsic.width() || depth.height() != intrinsic.height())
    throw InputError("depth image", "",
                     "size " + size_text(depth.width(), depth.height()) + " does not match the camera intrinsic's " +
                         size_text(intrinsic.width(), intrinsic.height()));
  if (depth.channels() != 1)
    throw InputError("depth image", "", "has " + std::to_string(depth.channels()) + " channels, expected 1");
  if (color != nullptr) {
    if (color->width() != depth.width() || color->height() != depth.height())
      throw InputError("colour image", "",
                       "size " + size_text(color->width(), color->height()) + " does not match the depth image's " +
                           size_text(depth.width(), depth.height()));
    if (color->channels() != 3)
      throw InputError("colour image", "", "has " + std::to_string(color->channels()) + " channels, expected 3");
    if (color_.empty()) color_.assign(tsdf_.size() * 3, 0);
  }
  const Eigen::Matrix4d world_to_camera = rigid_inverse(camera_to_world, "camera_to_world");
  const auto& o = options_;

  Frame f{};
  f.depth = depth.data();
  f.color = color != nullptr ? color->data() : nullptr;
  f.width = depth.width();
  f.height = depth.height();
  f.fx = static_cast<float>(intrinsic.fx());
  f.fy = static_cast<float>(intrinsic.fy());
  f.cx = static_cast<float>(intrinsic.cx());
  f.cy = static_cast<float>(intrinsic.cy());
  f.mu = o.truncation;
  f.inv_mu = 1.0f / o.truncation;
  f.max_depth = o.max_depth;
  const Eigen::Matrix3d r = world_to_camera.topLeftCorner<3, 3>();
  const Eigen::Vector3d centre0 = o.origin.cast<double>() + Eigen::Vector3d::Constant(0.5 * o.voxel_size);
  f.c0 = (r * centre0 + world_to_camera.topRightCorner<3, 1>()).cast<float>();
  f.ax = (r.col(0) * o.voxel_size).cast<float>();
  f.ay = (r.col(1) * o.voxel_size).cast<float>();
  f.az = (r.col(2) * o.voxel_size).cast<float>();

  const DepthPyramid pyramid(depth, o.max_depth);

  // Select the bricks that can hold a voxel within ±μ of an observed depth: octree descent from coarse blocks.
  struct Box {
    int i0, j0, k0, i1, j1, k1;  // voxel range [i0, i1) × [j0, j1) × [k0, k1)
  };
  auto may_hold_band = [&](const Box& b) {
    float zmin = std::numeric_limits<float>::infinity(), zmax = -zmin;
    float umin = zmin, umax = -zmin, vmin = zmin, vmax = -zmin;
    bool behind = false;
    for (int c = 0; c < 8; ++c) {
      const float i = static_cast<float>((c & 1) ? b.i1 - 1 : b.i0);
      const float j = static_cast<float>((c & 2) ? b.j1 - 1 : b.j0);
      const float k = static_cast<float>((c & 4) ? b.k1 - 1 : b.k0);
      const Eigen::Vector3f p = f.c0 + i * f.ax + j * f.ay + k * f.az;
      zmin = std::min(zmin, p.z());
      zmax = std::max(zmax, p.z());
      if (p.z() <= 1e-6f) {
        behind = true;
        continue;
      }
      const float u = f.fx * p.x() / p.z() + f.cx, v = f.fy * p.y() / p.z() + f.cy;
      umin = std::min(umin, u);
      umax = std::max(umax, u);
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    }
    if (zmax <= 1e-6f) return false;  // wholly behind the camera
    int u0 = 0, u1 = f.width - 1, v0 = 0, v1 = f.height - 1;
    if (!behind) {  // pixel = floor(u + 0.5), as in the voxel update
      if (umax + 0.5f < 0 || vmax + 0.5f < 0 || umin + 0.5f >= f.width || vmin + 0.5f >= f.height) return false;
      u0 = std::max(0, static_cast<int>(std::floor(umin + 0.5f)));
      u1 = std::min(f.width - 1, static_cast<int>(std::floor(umax + 0.5f)));
      v0 = std::max(0, static_cast<int>(std::floor(vmin + 0.5f)));
      v1 = std::min(f.height - 1, static_cast<int>(std::floor(vmax + 0.5f)));
    }
    float dlo, dhi;
    pyramid.range(u0, u1, v0, v1, dlo, dhi);
    return dlo <= zmax + f.mu && dhi >= zmin - f.mu;
  };
  std::vector<std::pair<std::size_t, std::uint8_t>> bricks;  // brick index, mask of its 4³ octants that pass
  std::vector<Box> stack;
  const int top = kB * kCoarse;
  for (int k = 0; k < o.dims.z(); k += top)
    for (int j = 0; j < o.dims.y(); j += top)
      for (int i = 0; i < o.dims.x(); i += top)
        stack.push_back(
            {i, j, k, std::min(i + top, o.dims.x()), std::min(j + top, o.dims.y()), std::min(k + top, o.dims.z())});
  while (!stack.empty()) {
    const Box b = stack.back();
    stack.pop_back();
    if (!may_hold_band(b)) continue;
    const int si = b.i1 - b.i0, sj = b.j1 - b.j0, sk = b.k1 - b.k0;
    if (si <= kB && sj <= kB && sk <= kB) {
      // The same test once more per 4³ octant: the band is thinner than a brick, so this halves the work.
      std::uint8_t mask = 0;
      for (int c = 0; c < 8; ++c) {
        const Box oct{(c & 1) ? b.i0 + kB / 2 : b.i0,
                      (c & 2) ? b.j0 + kB / 2 : b.j0,
                      (c & 4) ? b.k0 + kB / 2 : b.k0,
                      std::min((c & 1) ? b.i1 : b.i0 + kB / 2, b.i1),
                      std::min((c & 2) ? b.j1 : b.j0 + kB / 2, b.j1),
                      std::min((c & 4) ? b.k1 : b.k0 + kB / 2, b.k1)};
        if (oct.i0 < oct.i1 && oct.j0 < oct.j1 && oct.k0 < oct.k1 && may_hold_band(oct))
          mask = static_cast<std::uint8_t>(mask | (1u << c));
      }
      if (mask != 0)
        bricks.emplace_back(static_cast<std::size_t>(b.i0 / kB) +
                                static_cast<std::size_t>(bricks_dims_.x()) *
                                    (b.j0 / kB + static_cast<std::size_t>(bricks_dims_.y()) * (b.k0 / kB)),
                            mask);
      continue;
    }
    // Split each axis longer than a brick at a brick boundary near its middle.
    auto split = [](int a0, int a1) { return a1 - a0 <= kB ? a1 : a0 + ceil_div((a1 - a0) / 2, kB) * kB; };
    const int mi = split(b.i0, b.i1), mj = split(b.j0, b.j1), mk = split(b.k0, b.k1);
    for (int c = 0; c < 8; ++c) {
      Box child{(c & 1) ? mi : b.i0, (c & 2) ? mj : b.j0, (c & 4) ? mk : b.k0,
                (c & 1) ? b.i1 : mi, (c & 2) ? b.j1 : mj, (c & 4) ? b.k1 : mk};
      if (child.i0 < child.i1 && child.j0 < child.j1 && child.k0 < child.k1) stack.push_back(child);
    }
  }

  // Exact projective update of every voxel in the selected bricks, in memory order (bricks next to each other
  // along x share cache lines).
  std::sort(bricks.begin(), bricks.end());
  const int nx = o.dims.x(), ny = o.dims.y(), nz = o.dims.z();
  const float cap = std::round(o.max_weight * kWeightUnit);
  std::int16_t* tsdf = tsdf_.data();
  std::uint16_t* weight = weight_.data();
  std::uint8_t* rgb = color != nullptr ? color_.data() : nullptr;
  const int bx = bricks_dims_.x(), by = bricks_dims_.y();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, bricks.size(), 4), [&](const auto& range) {
    for (std::size_t q = range.begin(); q != range.end(); ++q) {
      const std::size_t b = bricks[q].first;
      const int bi0 = static_cast<int>(b % bx) * kB;
      const int bj0 = static_cast<int>((b / bx) % by) * kB;
      const int bk0 = static_cast<int>(b / (static_cast<std::size_t>(bx) * by)) * kB;
      bool touched = false;
      for (int oct = 0; oct < 8; ++oct) {
        if (!(bricks[q].second & (1u << oct))) continue;
        const int h = kB / 2;
        const int i0 = bi0 + ((oct & 1) ? h : 0), j0 = bj0 + ((oct & 2) ? h : 0), k0 = bk0 + ((oct & 4) ? h : 0);
        const int ni = std::min(h, nx - i0);
        for (int k = k0; k < std::min(k0 + h, nz); ++k)
          for (int j = j0; j < std::min(j0 + h, ny); ++j) {
            const Eigen::Vector3f row = f.c0 + static_cast<float>(j) * f.ay + static_cast<float>(k) * f.az;
            const std::size_t n0 = index(i0, j, k);
            for (int ii = 0; ii < ni; ++ii) {
              const float fi = static_cast<float>(i0 + ii);
              const float px = row.x() + fi * f.ax.x(), py = row.y() + fi * f.ax.y(), pz = row.z() + fi * f.ax.z();
              if (!(pz > 0)) continue;
              const float inv_z = 1.0f / pz;
              const float u = f.fx * px * inv_z + f.cx + 0.5f, v = f.fy * py * inv_z + f.cy + 0.5f;
              if (!(u >= 0 && u < static_cast<float>(f.width) && v >= 0 && v < static_cast<float>(f.height))) continue;
              const std::size_t pix = static_cast<std::size_t>(static_cast<int>(v)) * f.width + static_cast<int>(u);
              const float d = f.depth[pix];
              if (!(d > 0 && d <= f.max_depth)) continue;
              const float sdf = d - pz;
              if (sdf < -f.mu) continue;
              const float t = std::min(1.0f, sdf * f.inv_mu) * kTsdfScale;
              const std::size_t n = n0 + ii;
              const float w = weight[n];
              const float avg = (static_cast<float>(tsdf[n]) * w + t * kWeightUnit) / (w + kWeightUnit);
              tsdf[n] = static_cast<std::int16_t>(avg + (avg >= 0 ? 0.5f : -0.5f));
              if (rgb != nullptr) {
                for (int c = 0; c < 3; ++c) {
                  const float cv = (rgb[3 * n + c] * w + f.color[3 * pix + c] * kWeightUnit) / (w + kWeightUnit);
                  rgb[3 * n + c] = static_cast<std::uint8_t>(cv + 0.5f);
                }
              }
              weight[n] = static_cast<std::uint16_t>(std::min(w + kWeightUnit, cap));
              touched = true;
            }
          }
      }
      if (touched) bricks_[b] = 1;
    }
  });
  for (const auto& [b, mask] : bricks) {
    if (!bricks_[b]) continue;
    const int i = static_cast<int>(b % bx), j = static_cast<int>((b / bx) % by),
              k = static_cast<int>(b / (static_cast<std::size_t>(bx) * by));
    coarse_[static_cast<std::size_t>(i / kCoarse) +
            static_cast<std::size_t>(coarse_dims_.x()) *
                (j / kCoarse + static_cast<std::size_t>(coarse_dims_.y()) * (k / kCoarse))] = 1;
  }
}

namespace {
SdfGridView grid_view(const TsdfVolumeOptions& o, const std::vector<std::int16_t>& tsdf,
                      const std::vector<std::uint16_t>& weight, const std::vector<std::uint8_t>& color,
                      const std::vector<std::uint8_t>& bricks) {
  SdfGridView g;
  g.dims = o.dims;
  g.first_sample = o.origin + Eigen::Vector3f::Constant(0.5f * o.voxel_size);
  g.spacing = o.voxel_size;
  g.values_i16 = tsdf.data();
  g.i16_scale = 1.0f / TsdfVolume::kTsdfScale;
  g.weights = weight.data();
  g.colors = color.empty() ? nullptr : color.data();
  g.brick_size = TsdfVolume::kBrickSize;
  g.bricks = bricks.data();
  // Normalised TSDF values of neighbours across a true surface differ by well under 1.5; a jump from about +1 to
  // about −1 is the edge of what a view saw (a silhouette "skirt"), not surface.
  g.max_edge_jump = 1.5f;
  return g;
}
}  // namespace

TriangleMesh TsdfVolume::extract_triangle_mesh() const {
  return marching_cubes(grid_view(options_, tsdf_, weight_, color_, bricks_));
}

PointCloud TsdfVolume::extract_point_cloud() const {
  return extract_zero_crossings(grid_view(options_, tsdf_, weight_, color_, bricks_));
}

VertexNormalMap TsdfVolume::raycast(const PinholeCameraIntrinsic& intrinsic,
                                    const Eigen::Matrix4d& camera_to_world) const {
  rigid_inverse(camera_to_world, "camera_to_world");  // validates the pose
  const auto& o = options_;
  const int w = intrinsic.width(), h = intrinsic.height();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  VertexNormalMap out{Image<float>(w, h, 3, nan), Image<float>(w, h, 3, nan)};
  const Eigen::Matrix3f r = camera_to_world.topLeftCorner<3, 3>().cast<float>();
  // Grid coordinates: voxel (i,j,k)'s centre is at g = (i,j,k); g = (x − origin)/voxel − 0.5.
  const Eigen::Vector3f og =
      ((camera_to_world.topRightCorner<3, 1>().cast<float>() - o.origin) / o.voxel_size).array() - 0.5f;
  const Eigen::Vector3f hi = (o.dims.cast<float>().array() - 1.0f).matrix();
  const float step = 0.8f * o.truncation;  // world units
  const float inv_voxel = 1.0f / o.voxel_size;
  const int nx = o.dims.x(), ny = o.dims.y();
  const float fx = static_cast<float>(intrinsic.fx()), fy = static_cast<float>(intrinsic.fy());
  const float cx = static_cast<float>(intrinsic.cx()), cy = static_cast<float>(intrinsic.cy());

  // Trilinear tsdf at grid point g; false if g is outside or a corner is unobserved.
  auto trilinear = [&](const Eigen::Vector3f& g, float& value) {
    if (!(g.x() >= 0 && g.y() >= 0 && g.z() >= 0 && g.x() <= hi.x() && g.y() <= hi.y() && g.z() <= hi.z()))
      return false;
    int c[3];
    float fr[3];
    for (int a = 0; a < 3; ++a) {
      c[a] = std::min(static_cast<int>(g[a]), std::max(0, o.dims[a] - 2));
      fr[a] = g[a] - static_cast<float>(c[a]);
    }
    const std::size_t n = index(c[0], c[1], c[2]);
    const std::size_t dx = o.dims.x() > 1 ? 1 : 0, dy = o.dims.y() > 1 ? nx : 0,
                      dz = o.dims.z() > 1 ? static_cast<std::size_t>(nx) * ny : 0;
    const std::size_t corner[8] = {n, n + dx, n + dy, n + dx + dy, n + dz, n + dx + dz, n + dy + dz, n + dx + dy + dz};
    float v[8];
    for (int q = 0; q < 8; ++q) {
      if (weight_[corner[q]] == 0) return false;
      v[q] = static_cast<float>(tsdf_[corner[q]]);
    }
    const float x0 = v[0] + fr[0] * (v[1] - v[0]), x1 = v[2] + fr[0] * (v[3] - v[2]);
    const float x2 = v[4] + fr[0] * (v[5] - v[4]), x3 = v[6] + fr[0] * (v[7] - v[6]);
    const float y0 = x0 + fr[1] * (x1 - x0), y1 = x2 + fr[1] * (x3 - x2);
    value = (y0 + fr[2] * (y1 - y0)) / kTsdfScale;
    return true;
  };
  // Trilinear tsdf where all 8 corners are observed, else the nearest voxel's (where the band behind a surface seen
  // only at grazing angles is thinner than a cell); false if g is outside or unobserved.
  auto sample = [&](const Eigen::Vector3f& g, float& value) {
    if (trilinear(g, value)) return true;
    if (!(g.x() >= 0 && g.y() >= 0 && g.z() >= 0 && g.x() <= hi.x() && g.y() <= hi.y() && g.z() <= hi.z()))
      return false;
    const std::size_t n =
        index(static_cast<int>(g.x() + 0.5f), static_cast<int>(g.y() + 0.5f), static_cast<int>(g.z() + 0.5f));
    if (weight_[n] == 0) return false;
    value = static_cast<float>(tsdf_[n]) / kTsdfScale;
    return true;
  };
  auto block_of = [](const Eigen::Vector3f& g, int size) {
    return Eigen::Vector3i(static_cast<int>(g.x()) / size, static_cast<int>(g.y()) / size,
                           static_cast<int>(g.z()) / size);
  };
  // Ray parameter (world units) at which the ray leaves the block [lo, lo + size) of grid coordinates.
  auto block_exit = [](const Eigen::Vector3f& org, const Eigen::Vector3f& dir, const Eigen::Vector3i& block, int size) {
    float t = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (dir[a] > 0) t = std::min(t, (static_cast<float>((block[a] + 1) * size) - org[a]) / dir[a]);
      if (dir[a] < 0) t = std::min(t, (static_cast<float>(block[a] * size) - org[a]) / dir[a]);
    }
    return t;
  };

  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3f dir_world =
          r * Eigen::Vector3f((static_cast<float>(x) - cx) / fx, (static_cast<float>(y) - cy) / fy, 1.0f).normalized();
      const Eigen::Vector3f dg = dir_world * inv_voxel;  // grid units per metre
      // Slab intersection with the box of voxel centres [0, dims−1].
      float t0 = 0, t1 = std::numeric_limits<float>::infinity();
      bool miss = false;
      for (int a = 0; a < 3 && !miss; ++a) {
        if (dg[a] == 0) {
          miss = og[a] < 0 || og[a] > hi[a];
        } else {
          float ta = (0 - og[a]) / dg[a], tb = (hi[a] - og[a]) / dg[a];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
        }
      }
      if (miss || !(t0 <= t1)) continue;
      bool prev_valid = false;
      float prev_f = 0, prev_t = 0;
      for (float t = t0; t <= t1;) {
        const Eigen::Vector3f g = og + t * dg;
        const Eigen::Vector3f gc = g.cwiseMax(Eigen::Vector3f::Zero()).cwiseMin(hi);
        const Eigen::Vector3i cb = block_of(gc, kB * kCoarse);
        if (!coarse_[static_cast<std::size_t>(cb.x()) +
                     static_cast<std::size_t>(coarse_dims_.x()) *
                         (cb.y() + static_cast<std::size_t>(coarse_dims_.y()) * cb.z())]) {
          t = std::max(t + 1e-4f * o.voxel_size, block_exit(og, dg, cb, kB * kCoarse) + 1e-3f * o.voxel_size);
          prev_valid = false;
          continue;
        }
        const Eigen::Vector3i bb = block_of(gc, kB);
        if (!bricks_[static_cast<std::size_t>(bb.x()) +
                     static_cast<std::size_t>(bricks_dims_.x()) *
                         (bb.y() + static_cast<std::size_t>(bricks_dims_.y()) * bb.z())]) {
          t = std::max(t + 1e-4f * o.voxel_size, block_exit(og, dg, bb, kB) + 1e-3f * o.voxel_size);
          prev_valid = false;
          continue;
        }
        float fcur;
        if (sample(g, fcur)) {
          if (!prev_valid && fcur < 0) {
            // Entered observed space already behind a surface: look back in half-voxel steps (up to one step)
            // for the positive side that the coarse step jumped over.
            const float back = 0.5f * o.voxel_size;
            for (float tq = t - back; tq > t - step - back && tq >= t0; tq -= back) {
              float fq;
              if (!sample(og + tq * dg, fq)) break;
              if (fq > 0) {
                prev_valid = true;
                prev_f = fq;
                prev_t = tq;
                break;
              }
            }
          }
          if (prev_valid && prev_f > 0 && fcur < 0) {
            // Linear interpolation between the samples, refined by a few regula falsi steps (the tsdf saturates
            // at +1 more than μ in front of the surface, so one interpolation can be biased by up to a step).
            float ta = prev_t, fa = prev_f, tb = t, fb = fcur;
            float th = ta + (tb - ta) * fa / (fa - fb);
            for (int iter = 0; iter < 4; ++iter) {
              float fm;
              if (!sample(og + th * dg, fm)) break;
              if (fm > 0) {
                ta = th;
                fa = fm;
              } else {
                tb = th;
                fb = fm;
              }
              if (fa - fb <= 0) break;
              th = ta + (tb - ta) * fa / (fa - fb);
            }
            const Eigen::Vector3f gh = og + th * dg;
            // Normal: central differences of trilinear samples one voxel apart (half a voxel near gaps).
            Eigen::Vector3f grad;
            bool ok = true;
            for (int a = 0; a < 3 && ok; ++a) {
              float fp, fm;
              Eigen::Vector3f e = Eigen::Vector3f::Zero();
              e[a] = 1.0f;
              if (sample(gh + e, fp) && sample(gh - e, fm)) {
                grad[a] = fp - fm;
              } else if (sample(gh + 0.5f * e, fp) && sample(gh - 0.5f * e, fm)) {
                grad[a] = fp - fm;
              } else {
                ok = false;
              }
            }
            const float len = grad.norm();
            if (ok && len > 0) {
              const Eigen::Vector3f p = o.origin + (gh.array() + 0.5f).matrix() * o.voxel_size;
              const Eigen::Vector3f nrm = grad / len;
              for (int c = 0; c < 3; ++c) {
                out.vertices.at(x, y, c) = p[c];
                out.normals.at(x, y, c) = nrm[c];
              }
            }
            break;
          }
          if (prev_valid && prev_f < 0 && fcur > 0) break;  // left a surface from behind
          prev_valid = true;
          prev_f = fcur;
          prev_t = t;
        } else {
          prev_valid = false;
        }
        t += step;
      }
    }
  });
  return out;
}

}  // namespace mrf3d

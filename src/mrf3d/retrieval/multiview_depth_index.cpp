#include "mrf3d/retrieval/multiview_depth_index.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>
#include <string>

#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/sensor/raycasting_scene.h"
#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {

constexpr int kViews = 18;
constexpr float kHalfWidth = 1.05f;  // image square half-width in the normalised frame
constexpr float kStart = 1.5f;       // ray start distance from the origin

// A view: direction v and image axes u (columns) and w (rows).
struct View {
  Eigen::Vector3f v, u, w;
};

std::array<View, kViews> make_views() {
  std::array<View, kViews> views;
  int k = 0;
  for (int i = 0; i < 3; ++i)
    for (float s : {1.0f, -1.0f}) {
      View view;
      view.v = s * Eigen::Vector3f::Unit(i);
      view.u = Eigen::Vector3f::Unit((i + 1) % 3);
      view.w = Eigen::Vector3f::Unit((i + 2) % 3);
      views[static_cast<std::size_t>(k++)] = view;
    }
  const float r = std::sqrt(0.5f);
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      const int l = 3 - i - j;
      for (float s1 : {1.0f, -1.0f})
        for (float s2 : {1.0f, -1.0f}) {
          View view;
          view.v = r * (s1 * Eigen::Vector3f::Unit(i) + s2 * Eigen::Vector3f::Unit(j));
          view.u = Eigen::Vector3f::Unit(l);
          view.w = r * (s1 * Eigen::Vector3f::Unit(i) - s2 * Eigen::Vector3f::Unit(j));
          views[static_cast<std::size_t>(k++)] = view;
        }
    }
  return views;
}

const std::array<View, kViews>& views() {
  static const std::array<View, kViews> v = make_views();
  return v;
}

// The 48 signed permutation matrices.
std::vector<Eigen::Matrix3f> alignments() {
  std::vector<Eigen::Matrix3f> out;
  std::array<int, 3> perm{0, 1, 2};
  do {
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3f a = Eigen::Matrix3f::Zero();
      for (int r = 0; r < 3; ++r) a(r, perm[static_cast<std::size_t>(r)]) = (signs >> r) & 1 ? -1.0f : 1.0f;
      out.push_back(a);
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return out;
}

// Centroid, rotation (rows = principal axes, descending variance) and scale of a point set.
struct Pose {
  Eigen::Vector3f centroid;
  Eigen::Matrix3f rotation;
  float scale = 1;
};

Pose normalise_pose(const Points3f& p, const std::string& source) {
  Pose pose;
  pose.centroid = p.colwise().mean().transpose();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const Eigen::Vector3d d = (p.row(i).transpose() - pose.centroid).cast<double>();
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  Eigen::Matrix3f r;
  for (int a = 0; a < 3; ++a) r.row(a) = solver.eigenvectors().col(2 - a).cast<float>().transpose();
  pose.rotation = r;
  pose.scale = std::sqrt((p.rowwise() - pose.centroid.transpose()).rowwise().squaredNorm().maxCoeff());
  if (!(pose.scale > 0) || !std::isfinite(pose.scale)) throw InputError(source, "", "degenerate shape (zero extent)");
  return pose;
}

float depth_to_pixel(float t) {
  return t > 0 && std::isfinite(t) ? std::clamp(1.0f - (t - 0.5f) / 2.0f, 0.0f, 1.0f) : 0;
}

}  // namespace

MultiviewDepthIndex::MultiviewDepthIndex(MultiviewDepthOptions options) : options_(options) {
  if (options_.resolution < 8 || options_.resolution > 1024) throw Error("multiview-depth: resolution must be 8–1024");
  if (options_.frequencies < 1 || 2 * options_.frequencies > options_.resolution)
    throw Error("multiview-depth: frequencies must be 1–resolution/2");
  if (options_.surface_samples < 100) throw Error("multiview-depth: surface_samples must be ≥ 100");
}

int MultiviewDepthIndex::descriptor_size() const noexcept {
  return options_.frequencies * (2 * options_.frequencies - 1);
}

void MultiviewDepthIndex::reset() {
  categories_.clear();
  names_.clear();
  descriptors_.resize(0, 0);
  trained_ = false;
}

RowMatrixXf MultiviewDepthIndex::render_views(const TriangleMesh& mesh, Rng& rng, const std::string& source) const {
  if (mesh.empty()) throw InputError(source, "", "empty mesh (no triangles)");
  Points3f samples;
  try {
    samples = sample_surface(mesh, options_.surface_samples, rng);
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw InputError(source, "", e.what());
  }
  const Pose pose = normalise_pose(samples, source);
  const int n = options_.resolution;
  const Eigen::Index rays = static_cast<Eigen::Index>(kViews) * n * n;
  Points3f origins(rays, 3), directions(rays, 3);
  const Eigen::Matrix3f back = pose.scale * pose.rotation.transpose();  // normalised → object frame
  for (int k = 0; k < kViews; ++k) {
    const View& view = views()[static_cast<std::size_t>(k)];
    const Eigen::Vector3f d = back * view.v;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const float x = ((static_cast<float>(j) + 0.5f) / static_cast<float>(n) * 2 - 1) * kHalfWidth;
        const float y = ((static_cast<float>(i) + 0.5f) / static_cast<float>(n) * 2 - 1) * kHalfWidth;
        const Eigen::Index r = (static_cast<Eigen::Index>(k) * n + i) * n + j;
        origins.row(r) = (pose.centroid + back * (-kStart * view.v + x * view.u + y * view.w)).transpose();
        directions.row(r) = d.transpose();
      }
  }
  const RaycastingScene scene(mesh);
  const Eigen::VectorXf t = scene.cast_rays(origins, directions);
  RowMatrixXf images(kViews, static_cast<Eigen::Index>(n) * n);
  for (Eigen::Index r = 0; r < rays; ++r) images.data()[r] = depth_to_pixel(t[r]);
  return images;
}

RowMatrixXf MultiviewDepthIndex::render_views(const PointCloud& cloud, const std::string& source) const {
  if (cloud.size() < 10)
    throw InputError(source, "", "point cloud too small: " + std::to_string(cloud.size()) + " points, need 10");
  const Pose pose = normalise_pose(cloud.points(), source);
  const int n = options_.resolution;
  RowMatrixXf depth =
      RowMatrixXf::Constant(kViews, static_cast<Eigen::Index>(n) * n, std::numeric_limits<float>::infinity());
  const Eigen::Matrix3f to_normal = pose.rotation / pose.scale;
  tbb::parallel_for(0, kViews, [&](int k) {
    const View& view = views()[static_cast<std::size_t>(k)];
    float* img = depth.row(k).data();
    for (Eigen::Index p = 0; p < cloud.size(); ++p) {
      const Eigen::Vector3f q = to_normal * (cloud.points().row(p).transpose() - pose.centroid);
      const float t = q.dot(view.v) + kStart;
      const int cj = static_cast<int>(std::floor((q.dot(view.u) / kHalfWidth + 1) * 0.5f * static_cast<float>(n)));
      const int ci = static_cast<int>(std::floor((q.dot(view.w) / kHalfWidth + 1) * 0.5f * static_cast<float>(n)));
      for (int i = std::max(0, ci - 1); i <= std::min(n - 1, ci + 1); ++i)
        for (int j = std::max(0, cj - 1); j <= std::min(n - 1, cj + 1); ++j) {
          float& pix = img[i * n + j];
          pix = std::min(pix, t);
        }
    }
  });
  for (Eigen::Index r = 0; r < depth.size(); ++r) depth.data()[r] = depth_to_pixel(depth.data()[r]);
  return depth;
}

RowMatrixXf MultiviewDepthIndex::describe(const RowMatrixXf& images) const {
  const int n = options_.resolution, k = options_.frequencies, nv = 2 * k - 1;
  // Twiddles: column pass for v ∈ (−K, K), row pass for u ∈ [0, K).
  std::vector<float> cv(static_cast<std::size_t>(n * nv)), sv(cv.size()), cu(static_cast<std::size_t>(n * k)),
      su(cu.size());
  const double two_pi = 2 * std::numbers::pi;
  for (int j = 0; j < n; ++j) {
    for (int v = 0; v < nv; ++v) {
      const double a = -two_pi * (v - (k - 1)) * j / n;
      cv[static_cast<std::size_t>(j * nv + v)] = static_cast<float>(std::cos(a));
      sv[static_cast<std::size_t>(j * nv + v)] = static_cast<float>(std::sin(a));
    }
    for (int u = 0; u < k; ++u) {
      const double a = -two_pi * u * j / n;
      cu[static_cast<std::size_t>(j * k + u)] = static_cast<float>(std::cos(a));
      su[static_cast<std::size_t>(j * k + u)] = static_cast<float>(std::sin(a));
    }
  }
  RowMatrixXf out(images.rows(), descriptor_size());
  const float inv = 1.0f / static_cast<float>(n * n);
  tbb::parallel_for(Eigen::Index{0}, images.rows(), [&](Eigen::Index view) {
    const float* f = images.row(view).data();
    std::vector<float> gr(static_cast<std::size_t>(n * nv)), gi(gr.size());
    for (int i = 0; i < n; ++i)
      for (int v = 0; v < nv; ++v) {
        float re = 0, im = 0;
        for (int j = 0; j < n; ++j) {
          const float x = f[i * n + j];
          re += x * cv[static_cast<std::size_t>(j * nv + v)];
          im += x * sv[static_cast<std::size_t>(j * nv + v)];
        }
        gr[static_cast<std::size_t>(i * nv + v)] = re;
        gi[static_cast<std::size_t>(i * nv + v)] = im;
      }
    for (int u = 0; u < k; ++u)
      for (int v = 0; v < nv; ++v) {
        float re = 0, im = 0;
        for (int i = 0; i < n; ++i) {
          const float c = cu[static_cast<std::size_t>(i * k + u)], s = su[static_cast<std::size_t>(i * k + u)];
          const float a = gr[static_cast<std::size_t>(i * nv + v)], b = gi[static_cast<std::size_t>(i * nv + v)];
          re += a * c - b * s;
          im += a * s + b * c;
        }
        out(view, u * nv + v) = std::sqrt(re * re + im * im) * inv;
      }
  });
  return out;
}

std::vector<float> MultiviewDepthIndex::distances(const RowMatrixXf& query_views) const {
  if (!trained_) throw Error("multiview-depth: score() before train()");
  const int n = options_.resolution;
  const int m = descriptor_size();
  const auto& vs = views();
  const std::vector<Eigen::Matrix3f> align = alignments();
  // The query's images under every alignment: a permutation of the views and a flip/transpose of each image.
  RowMatrixXf aligned(static_cast<Eigen::Index>(align.size()) * kViews, query_views.cols());
  for (std::size_t a = 0; a < align.size(); ++a) {
    const Eigen::Matrix3f at = align[a].transpose();
    for (int k = 0; k < kViews; ++k) {
      const Eigen::Vector3f v2 = at * vs[static_cast<std::size_t>(k)].v;
      int k2 = 0;
      for (int c = 0; c < kViews; ++c)
        if ((vs[static_cast<std::size_t>(c)].v - v2).squaredNorm() < 1e-6f) k2 = c;
      const View& t = vs[static_cast<std::size_t>(k2)];
      const Eigen::Vector3f au = at * vs[static_cast<std::size_t>(k)].u, aw = at * vs[static_cast<std::size_t>(k)].w;
      const float ca = au.dot(t.u), cb = au.dot(t.w), cc = aw.dot(t.u), cd = aw.dot(t.w);
      // x' = ca·x + cc·y (column), y' = cb·x + cd·y (row); ±1/0 coefficients.
      auto coord = [n](float cx, float cy, int j, int i) {
        if (cx > 0.5f) return j;
        if (cx < -0.5f) return n - 1 - j;
        return cy > 0.5f ? i : n - 1 - i;
      };
      float* dst = aligned.row(static_cast<Eigen::Index>(a) * kViews + k).data();
      const float* src = query_views.row(k2).data();
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) dst[i * n + j] = src[coord(cb, cd, j, i) * n + coord(ca, cc, j, i)];
    }
  }
  const RowMatrixXf d = describe(aligned);  // (48·18) × m
  std::vector<float> out(static_cast<std::size_t>(size()));
  tbb::parallel_for(0, size(), [&](int model) {
    const Eigen::Map<const RowMatrixXf> md(descriptors_.row(model).data(), kViews, m);
    float best = std::numeric_limits<float>::infinity();
    for (std::size_t a = 0; a < align.size(); ++a)
      best = std::min(best, (d.middleRows(static_cast<Eigen::Index>(a) * kViews, kViews) - md).cwiseAbs().sum());
    out[static_cast<std::size_t>(model)] = best;
  });
  return out;
}

void MultiviewDepthIndex::add(const std::string& category, const std::string& name, const TriangleMesh& mesh,
                              Rng& rng) {
  if (trained_) throw Error("multiview-depth: add() after train(); reset() first");
  const RowMatrixXf d = describe(render_views(mesh, rng, name));
  descriptors_.conservativeResize(descriptors_.rows() + 1, d.size());
  descriptors_.row(descriptors_.rows() - 1) = Eigen::Map<const Eigen::RowVectorXf>(d.data(), d.size());
  categories_.push_back(category);
  names_.push_back(name);
}

void MultiviewDepthIndex::train(Rng& /*rng*/) {
  if (size() == 0) throw Error("multiview-depth: train() with no models added");
  trained_ = true;
}

std::vector<float> MultiviewDepthIndex::score(const TriangleMesh& query, Rng& rng, const std::string& source) const {
  if (!trained_) throw Error("multiview-depth: score() before train()");
  std::vector<float> s = distances(render_views(query, rng, source));
  for (float& v : s) v = -v;
  return s;
}

std::vector<float> MultiviewDepthIndex::score(const PointCloud& query, Rng& /*rng*/, const std::string& source) const {
  if (!trained_) throw Error("multiview-depth: score() before train()");
  std::vector<float> s = distances(render_views(query, source));
  for (float& v : s) v = -v;
  return s;
}

void MultiviewDepthIndex::save(const std::filesystem::path& path) const {
  if (!trained_) throw Error("multiview-depth: save() before train()");
  BinaryWriter w;
  w.write_pod<std::int32_t>(options_.resolution);
  w.write_pod<std::int32_t>(options_.frequencies);
  w.write_pod<std::int32_t>(options_.surface_samples);
  w.write_pod<std::uint64_t>(names_.size());
  for (std::size_t i = 0; i < names_.size(); ++i) {
    w.write_string(categories_[i]);
    w.write_string(names_[i]);
  }
  w.write_vector(std::span<const float>(descriptors_.data(), static_cast<std::size_t>(descriptors_.size())));
  write_binary_file(path, kFormat, kVersion, w);
}

std::unique_ptr<MultiviewDepthIndex> MultiviewDepthIndex::load(const std::filesystem::path& path) {
  BinaryReader r = read_binary_file(path, kFormat, kVersion);
  MultiviewDepthOptions o;
  o.resolution = r.read_pod<std::int32_t>();
  o.frequencies = r.read_pod<std::int32_t>();
  o.surface_samples = r.read_pod<std::int32_t>();
  std::unique_ptr<MultiviewDepthIndex> index;
  try {
    index = std::make_unique<MultiviewDepthIndex>(o);
  } catch (const Error& e) {
    r.fail("options", e.what());
  }
  const auto models = r.read_pod<std::uint64_t>();
  if (models == 0 || models > r.remaining()) r.fail("model count", "implausible model count " + std::to_string(models));
  for (std::uint64_t i = 0; i < models; ++i) {
    index->categories_.push_back(r.read_string());
    index->names_.push_back(r.read_string());
  }
  const Eigen::Index cols = static_cast<Eigen::Index>(kViews) * index->descriptor_size();
  index->descriptors_.resize(static_cast<Eigen::Index>(models), cols);
  r.read_array(index->descriptors_.data(), static_cast<std::size_t>(index->descriptors_.size()), "descriptors");
  r.expect_end();
  if (!index->descriptors_.allFinite()) r.fail("descriptors", "non-finite value");
  index->trained_ = true;
  return index;
}

}  // namespace mrf3d

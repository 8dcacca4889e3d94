#include "mrf3d/retrieval/compute_sisi_features.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#if defined(__SSE2__)
#include <immintrin.h>
#endif
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "mrf3d/geometry/estimate_normals.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/radix_sort.h"

namespace mrf3d {

namespace {

void check_options(const SisiOptions& o) {
  auto bad = [](const std::string& what) { throw Error("compute_sisi_features: invalid option: " + what); };
  if (o.samples < 50) bad("samples < 50");
  if (!(o.spacing >= 0 && o.spacing < 1)) bad("spacing must be in [0, 1)");
  if (o.max_samples < 50) bad("max_samples < 50");
  if (o.min_samples < 1 || o.min_samples > o.max_samples) bad("min_samples must be in [1, max_samples]");
  if (o.descriptor_oversampling < 1) bad("descriptor_oversampling < 1");
  if (o.min_points < 10) bad("min_points < 10");
  if (o.normal_neighbours < 3) bad("normal_neighbours < 3");
  if (!(o.smoothing_width > 0) || !std::isfinite(o.smoothing_width)) bad("smoothing_width must be > 0");
  if (!(o.sigma_min > 0) || !std::isfinite(o.sigma_min)) bad("sigma_min must be > 0");
  if (o.levels_per_octave < 1) bad("levels_per_octave < 1");
  if (o.levels < 4) bad("levels < 4 (need three displacement levels)");
  if (o.k_extremum < 1) bad("k_extremum < 1");
  if (!(o.min_response >= 0)) bad("min_response < 0");
  if (!(o.nms_radius >= 0)) bad("nms_radius < 0");
  if (o.max_keypoints < 0) bad("max_keypoints < 0");
  if (!(o.support_radius > 0) || !std::isfinite(o.support_radius)) bad("support_radius must be > 0");
  if (!(o.normal_radius > 0) || !std::isfinite(o.normal_radius)) bad("normal_radius must be > 0");
  if (o.radial_bins < 1 || o.elevation_bins < 1) bad("spin-image bins must be ≥ 1");
  if (o.dense_points < 0) bad("dense_points < 0");
  if (o.dense_scales < 1) bad("dense_scales < 1");
  if (!(o.border_margin >= 0) || !std::isfinite(o.border_margin)) bad("border_margin < 0");
}

// Number of occupied voxels of side v, and optionally the voxel means (in key order, each summed in point order).
std::int64_t voxel_thin(const Points3f& points, const Eigen::Vector3f& origin, float v, Points3f* means) {
  const Eigen::Index n = points.rows();
  std::vector<std::uint64_t> keys(static_cast<std::size_t>(n)), key_scratch;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3f c = (points.row(i).transpose() - origin) / v;
    const auto ix = static_cast<std::uint64_t>(std::max(0.0f, std::floor(c.x())));
    const auto iy = static_cast<std::uint64_t>(std::max(0.0f, std::floor(c.y())));
    const auto iz = static_cast<std::uint64_t>(std::max(0.0f, std::floor(c.z())));
    keys[static_cast<std::size_t>(i)] = (std::min<std::uint64_t>(ix, 0x1FFFFF) << 42) |
                                        (std::min<std::uint64_t>(iy, 0x1FFFFF) << 21) |
                                        std::min<std::uint64_t>(iz, 0x1FFFFF);
  }
  // A stable sort of the keys from point order: the (key, point) order.
  std::vector<int> order, order_scratch;
  if (means != nullptr) {
    order.resize(keys.size());
    std::iota(order.begin(), order.end(), 0);
    radix_sort(keys, order, key_scratch, order_scratch);
  } else {
    radix_sort(keys, key_scratch);
  }
  std::int64_t count = 0;
  for (std::size_t i = 0; i < keys.size(); ++i)
    if (i == 0 || keys[i] != keys[i - 1]) ++count;
  if (means != nullptr) {
    means->resize(count, 3);
    std::int64_t out = -1;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int members = 0;
    for (std::size_t i = 0; i <= keys.size(); ++i) {
      if (i == keys.size() || (i > 0 && keys[i] != keys[i - 1])) {
        means->row(out) = (sum / members).cast<float>().transpose();
        sum.setZero();
        members = 0;
        if (i == keys.size()) break;
      }
      if (members == 0) ++out;
      sum += points.row(order[i]).transpose().cast<double>();
      ++members;
    }
  }
  return count;
}

// Thins points on a voxel grid whose side is tuned to leave about `target` voxel means.
Points3f thin_to_uniform(const Points3f& points, int target) {
  const Eigen::Vector3f lo = points.colwise().minCoeff().transpose();
  const Eigen::Vector3f hi = points.colwise().maxCoeff().transpose();
  const float diag = (hi - lo).norm();
  if (!(diag > 0)) return points;
  float v = diag / std::sqrt(static_cast<float>(target));
  float best_v = v;
  double best_err = std::numeric_limits<double>::infinity();
  for (int iter = 0; iter < 8; ++iter) {
    const std::int64_t count = voxel_thin(points, lo, v, nullptr);
    const double err = std::abs(std::log(static_cast<double>(count) / target));
    if (err < best_err) {
      best_err = err;
      best_v = v;
    }
    if (err < 0.05 || count >= points.rows()) break;
    v *= static_cast<float>(std::sqrt(static_cast<double>(count) / target));
  }
  Points3f means;
  voxel_thin(points, lo, best_v, &means);
  return means;
}

// Voxel means on a grid of side v (origin at the points' minimum corner).
Points3f thin_on_grid(const Points3f& points, float v) {
  const Eigen::Vector3f lo = points.colwise().minCoeff().transpose();
  Points3f means;
  voxel_thin(points, lo, v, &means);
  return means;
}

// The diameter (largest pairwise distance) of the points, exactly over at most ~1500 voxel means: rotation
// invariant, and a partial view of 2–4 sides of an object usually still spans it (unlike its area or sample count).
float point_set_diameter(const Points3f& points) {
  const Points3f coarse = points.rows() > 1500 ? thin_to_uniform(points, 1000) : points;
  const Eigen::Index n = coarse.rows();
  // Rows in parallel; then the first row reaching the largest distance, as one serial scan would keep.
  std::vector<float> row_best(static_cast<std::size_t>(n), 0.0f);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 16), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      float b = 0;
      for (Eigen::Index j = i + 1; j < n; ++j) b = std::max(b, (coarse.row(i) - coarse.row(j)).squaredNorm());
      row_best[static_cast<std::size_t>(i)] = b;
    }
  });
  float best = 0;
  Eigen::Index bi = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (row_best[static_cast<std::size_t>(i)] > best) {
      best = row_best[static_cast<std::size_t>(i)];
      bi = i;
    }
  // Voxel means sit up to half a voxel inside the extremes, depending on the grid's orientation: refine with
  // farthest-point steps over all points from the coarse end.
  Eigen::Vector3f from = coarse.row(bi).transpose();
  for (int step = 0; step < 3; ++step) {
    Eigen::Index far = 0;
    ((points.rowwise() - from.transpose()).rowwise().squaredNorm()).maxCoeff(&far);
    const Eigen::Vector3f to = points.row(far).transpose();
    best = std::max(best, (to - from).squaredNorm());
    from = to;
  }
  return std::sqrt(best);
}

// Compressed rows of the row-normalised Gaussian smoothing weights over fixed neighbourhoods.
struct SmoothingGraph {
  std::vector<std::int64_t> offsets;  // n + 1 row starts
  std::vector<int> index;             // neighbour sample ids
  std::vector<float> weight;          // row-normalised weights
};

SmoothingGraph build_smoothing_graph(const KdTree3f& tree, float tau) {
  const Points3f& p = tree.points();
  const Eigen::Index n = p.rows();
  std::vector<std::vector<std::pair<int, float>>> rows(static_cast<std::size_t>(n));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 128), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      auto nb = tree.radius_search(p.row(i).transpose(), 3.0f * tau);
      float total = 0;
      for (auto& [j, d2] : nb) {
        d2 = std::exp(-d2 / (2.0f * tau * tau));
        total += d2;
      }
      for (auto& e : nb) e.second /= total;
      rows[static_cast<std::size_t>(i)] = std::move(nb);
    }
  });
  SmoothingGraph g;
  g.offsets.resize(static_cast<std::size_t>(n) + 1, 0);
  for (Eigen::Index i = 0; i < n; ++i)
    g.offsets[static_cast<std::size_t>(i) + 1] =
        g.offsets[static_cast<std::size_t>(i)] + static_cast<std::int64_t>(rows[static_cast<std::size_t>(i)].size());
  g.index.resize(static_cast<std::size_t>(g.offsets.back()));
  g.weight.resize(g.index.size());
  for (Eigen::Index i = 0; i < n; ++i) {
    std::size_t at = static_cast<std::size_t>(g.offsets[static_cast<std::size_t>(i)]);
    for (const auto& [j, w] : rows[static_cast<std::size_t>(i)]) {
      g.index[at] = j;
      g.weight[at] = w;
      ++at;
    }
  }
  return g;
}

// Positions as x, y, z, 0 per sample: a step reads a neighbour with one 16-byte load and sums x, y, z in one
// register, each lane with the scalar code's operations in its order (bit-identical sums, no FMA contraction without
// -mfma). Load-port bound, so two rows run interleaved.
std::vector<float> padded_positions(const Points3f& p) {
  std::vector<float> out(4 * static_cast<std::size_t>(p.rows()), 0.0f);
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    for (int a = 0; a < 3; ++a) out[4 * static_cast<std::size_t>(i) + static_cast<std::size_t>(a)] = p(i, a);
  return out;
}

void smooth_once(const SmoothingGraph& g, const std::vector<float>& in, std::vector<float>& out) {
  const auto n = static_cast<Eigen::Index>(g.offsets.size()) - 1;
  const std::int64_t* off = g.offsets.data();
  const int* index = g.index.data();
  const float* weight = g.weight.data();
  const float* src = in.data();
  float* dst = out.data();
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 512), [&](const tbb::blocked_range<Eigen::Index>& r) {
#if defined(__SSE2__)
    auto term = [&](std::int64_t k) {
      return _mm_mul_ps(_mm_set1_ps(weight[k]), _mm_loadu_ps(src + 4 * static_cast<std::ptrdiff_t>(index[k])));
    };
    Eigen::Index i = r.begin();
    for (; i + 1 < r.end(); i += 2) {
      __m128 a = _mm_setzero_ps(), b = _mm_setzero_ps();
      std::int64_t ka = off[i], kb = off[i + 1];
      const std::int64_t ea = off[i + 1], eb = off[i + 2];
      for (; ka < ea && kb < eb; ++ka, ++kb) {
        a = _mm_add_ps(a, term(ka));
        b = _mm_add_ps(b, term(kb));
      }
      for (; ka < ea; ++ka) a = _mm_add_ps(a, term(ka));
      for (; kb < eb; ++kb) b = _mm_add_ps(b, term(kb));
      _mm_storeu_ps(dst + 4 * i, a);
      _mm_storeu_ps(dst + 4 * (i + 1), b);
    }
    for (; i < r.end(); ++i) {
      __m128 a = _mm_setzero_ps();
      for (std::int64_t k = off[i]; k < off[i + 1]; ++k) a = _mm_add_ps(a, term(k));
      _mm_storeu_ps(dst + 4 * i, a);
    }
#else
    for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
      float x = 0, y = 0, z = 0;
      for (std::int64_t k = off[i]; k < off[i + 1]; ++k) {
        const float* q = src + 4 * static_cast<std::ptrdiff_t>(index[k]);
        x += weight[k] * q[0];
        y += weight[k] * q[1];
        z += weight[k] * q[2];
      }
      dst[4 * i] = x;
      dst[4 * i + 1] = y;
      dst[4 * i + 2] = z;
      dst[4 * i + 3] = 0;
    }
#endif
  });
}

// Distance of every sample to the surface's border (holes, the rim of a partial view): a border sample's
// neighbours within radius r lie to one side, so their mean is offset in the tangent plane by ~0.42 r (half disc)
// against ~0 inside. +inf everywhere when there is no border.
std::vector<float> distance_to_border(const KdTree3f& tree, const Points3f& normals, float r) {
  const Points3f& p = tree.points();
  const Eigen::Index n = p.rows();
  std::vector<char> border(static_cast<std::size_t>(n), 0);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& range) {
    for (Eigen::Index i = range.begin(); i != range.end(); ++i) {
      const Eigen::Vector3f q = p.row(i).transpose();
      const auto nb = tree.radius_search(q, r);
      if (nb.size() < 4) {
        border[static_cast<std::size_t>(i)] = 1;
        continue;
      }
      Eigen::Vector3f mean = Eigen::Vector3f::Zero();
      for (const auto& e : nb) mean += p.row(e.first).transpose();
      Eigen::Vector3f d = mean / static_cast<float>(nb.size()) - q;
      const Eigen::Vector3f nrm = normals.row(i).transpose();
      d -= nrm.dot(d) * nrm;
      border[static_cast<std::size_t>(i)] = d.norm() > 0.25f * r;
    }
  });
  std::vector<int> ids;
  for (Eigen::Index i = 0; i < n; ++i)
    if (border[static_cast<std::size_t>(i)]) ids.push_back(static_cast<int>(i));
  std::vector<float> dist(static_cast<std::size_t>(n), std::numeric_limits<float>::infinity());
  if (ids.empty()) return dist;
  Points3f bp(static_cast<Eigen::Index>(ids.size()), 3);
  for (std::size_t k = 0; k < ids.size(); ++k) bp.row(static_cast<Eigen::Index>(k)) = p.row(ids[k]);
  const KdTree3f btree(bp);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 512), [&](const tbb::blocked_range<Eigen::Index>& range) {
    for (Eigen::Index i = range.begin(); i != range.end(); ++i)
      dist[static_cast<std::size_t>(i)] = std::sqrt(btree.nearest(p.row(i).transpose()).second);
  });
  return dist;
}

struct Candidate {
  int sample;      // sample id
  int level;       // displacement level s
  float response;  // |D_s|
};

// The spin image of point p at scale sc over the dense samples (normal: PCA over normal_radius·sc, sign towards
// the side with less surface; fallback when too few neighbours). Writes rb·eb values (unit L2 norm) and the normal.
void describe_point(const Points3f& dense, const KdTree3f& dense_tree, const Eigen::Vector3f& p, float sc,
                    const Eigen::Vector3f& fallback_normal, const SisiOptions& o, float* hist,
                    Eigen::Vector3f& normal_out) {
  const int rb = o.radial_bins, eb = o.elevation_bins;
  const float radius = static_cast<float>(o.support_radius) * sc;
  const auto nb = dense_tree.radius_search(p, radius);
  // PCA normal over the inner neighbourhood (sorted by distance: a prefix).
  const float nr2 = static_cast<float>(o.normal_radius * o.normal_radius) * sc * sc;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
  int count = 0;
  for (const auto& [j, d2] : nb) {
    if (d2 > nr2) break;
    const Eigen::Vector3d q = (dense.row(j).transpose() - p).cast<double>();
    sum += q;
    sq.noalias() += q * q.transpose();
    ++count;
  }
  Eigen::Vector3f normal = fallback_normal;
  if (count >= 3) {
    const Eigen::Vector3d mean = sum / count;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
    solver.computeDirect(sq / count - mean * mean.transpose(), Eigen::ComputeEigenvectors);
    const Eigen::Vector3d e = solver.eigenvectors().col(0);
    if (e.allFinite() && e.norm() > 0) normal = e.normalized().cast<float>();
  }
  // Sign: towards the side with less of the support's surface.
  double elevation_sum = 0;
  for (const auto& [j, d2] : nb) elevation_sum += normal.dot(dense.row(j).transpose() - p);
  if (elevation_sum > 0) normal = -normal;
  // Bilinearly binned spin image.
  std::fill(hist, hist + rb * eb, 0.0f);
  const float inv_r = 1.0f / radius;
  for (const auto& [j, d2] : nb) {
    const Eigen::Vector3f d = dense.row(j).transpose() - p;
    const float beta = normal.dot(d) * inv_r;
    const float alpha = std::sqrt(std::max(0.0f, d2 * inv_r * inv_r - beta * beta));
    const float ac = std::min(alpha, 1.0f) * static_cast<float>(rb) - 0.5f;
    const float bc = (std::clamp(beta, -1.0f, 1.0f) + 1.0f) * 0.5f * static_cast<float>(eb) - 0.5f;
    const int a0 = static_cast<int>(std::floor(ac)), b0 = static_cast<int>(std::floor(bc));
    const float fa = ac - static_cast<float>(a0), fb = bc - static_cast<float>(b0);
    for (int da = 0; da < 2; ++da) {
      const int ai = a0 + da;
      if (ai < 0 || ai >= rb) continue;
      const float wa = da ? fa : 1.0f - fa;
      for (int db = 0; db < 2; ++db) {
        const int bi = b0 + db;
        if (bi < 0 || bi >= eb) continue;
        hist[ai * eb + bi] += wa * (db ? fb : 1.0f - fb);
      }
    }
  }
  float norm2 = 0;
  for (int b = 0; b < rb * eb; ++b) norm2 += hist[b] * hist[b];
  if (norm2 > 0) {
    const float inv = 1.0f / std::sqrt(norm2);
    for (int b = 0; b < rb * eb; ++b) hist[b] *= inv;
  }
  normal_out = normal;
}

// grid_side > 0: the samples are voxel means on a grid of that side and h = 0.67·grid_side, their typical mean
// nearest-neighbour spacing (measured 0.65–0.69 on shapedb meshes); measuring it instead would make h depend on
// how the surface lies in the grid, i.e. on the input's rotation (4–5 % on the milk carton).
SisiFeatures features_from_samples(const Points3f& samples, const Points3f& dense, const SisiOptions& o,
                                   const std::string& source, float grid_side = 0) {
  const Eigen::Index n = samples.rows();
  if (n < o.min_points)
    throw InputError(source, "",
                     "point cloud too small for features: " + std::to_string(n) +
                         " surface samples after thinning, need " + std::to_string(o.min_points));
  const KdTree3f tree(samples);

  // Sample spacing h (measured only without a grid side) and per-sample PCA normals.
  float h = 0.67f * grid_side;
  if (!(grid_side > 0)) {
    std::vector<double> nearest(static_cast<std::size_t>(n), 0.0);
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 512), [&](const tbb::blocked_range<Eigen::Index>& r) {
      int idx[2];
      float d2[2];
      for (Eigen::Index i = r.begin(); i != r.end(); ++i)
        if (tree.knn(samples.row(i).transpose(), 2, idx, d2) == 2)
          nearest[static_cast<std::size_t>(i)] = std::sqrt(static_cast<double>(d2[1]));
    });
    double spacing_sum = 0;  // in sample order, as before
    for (const double v : nearest) spacing_sum += v;
    h = static_cast<float>(spacing_sum / static_cast<double>(n));
  }
  if (!(h > 0)) throw InputError(source, "", "point cloud too small for features: all points coincide");
  const Eigen::Vector3f centroid = samples.colwise().mean().transpose();
  // One k-nearest search serves the normals (normal_neighbours) and the extremum test (k_extremum + 1): the first
  // k of a longer list are the k nearest, in the same order.
  const int k = static_cast<int>(std::min<Eigen::Index>(o.k_extremum + 1, n));
  const int knn_stride = static_cast<int>(std::min<Eigen::Index>(std::max(o.k_extremum + 1, o.normal_neighbours), n));
  std::vector<int> knn_index(static_cast<std::size_t>(n) * static_cast<std::size_t>(knn_stride));
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    std::vector<float> d2(static_cast<std::size_t>(knn_stride));
    for (Eigen::Index i = r.begin(); i != r.end(); ++i)
      tree.knn(samples.row(i).transpose(), knn_stride, knn_index.data() + static_cast<std::size_t>(i) * knn_stride,
               d2.data());
  });
  const Points3f sample_normals = estimate_normals(samples, knn_index, knn_stride, o.normal_neighbours, centroid);

  // Scale space: level s after t_s smoothing steps, σ_s = τ√t_s.
  const float tau = static_cast<float>(o.smoothing_width) * h;
  const SmoothingGraph graph = build_smoothing_graph(tree, tau);
  std::vector<int> steps(static_cast<std::size_t>(o.levels));
  std::vector<float> sigma(static_cast<std::size_t>(o.levels));
  for (int s = 0; s < o.levels; ++s) {
    const double target = o.sigma_min * std::pow(2.0, static_cast<double>(s) / o.levels_per_octave) / o.smoothing_width;
    int t = std::max(1, static_cast<int>(std::lround(target * target)));
    if (s > 0) t = std::max(t, steps[static_cast<std::size_t>(s) - 1] + 1);
    steps[static_cast<std::size_t>(s)] = t;
    sigma[static_cast<std::size_t>(s)] = tau * std::sqrt(static_cast<float>(t));
  }
  const int dlevels = o.levels - 1;
  RowMatrixXf response(dlevels, n);  // D_s(i)
  {
    std::vector<float> cur = padded_positions(samples), next(cur.size()), prev_level(cur.size());
    using Row = Eigen::Map<const Eigen::RowVector3f>;
    int done = 0;
    for (int s = 0; s < o.levels; ++s) {
      for (; done < steps[static_cast<std::size_t>(s)]; ++done) {
        smooth_once(graph, cur, next);
        cur.swap(next);
      }
      if (s > 0) {
        const float inv = 1.0f / sigma[static_cast<std::size_t>(s) - 1];
        for (Eigen::Index i = 0; i < n; ++i)
          response(s - 1, i) =
              (Row(prev_level.data() + 4 * i) - Row(cur.data() + 4 * i)).dot(sample_normals.row(i)) * inv;
      }
      prev_level = cur;
    }
  }

  // Extrema of |D| over space (k nearest samples) and scale (adjacent levels).
  // Near a border the smoothing pulls the surface inward, a response of the cut and not of the shape: a partial
  // scan's rim would give keypoints the complete model lacks.
  std::vector<float> border_distance;
  if (o.border_margin > 0) border_distance = distance_to_border(tree, sample_normals, 3.0f * h);
  std::vector<Candidate> candidates, border_candidates;
  float max_abs = 0;
  // Per level: the extremum test of every sample in parallel (0 = none, 1 = extremum, 2 = one near a border),
  // then the candidates collected in (level, sample) order.
  std::vector<std::uint8_t> kind(static_cast<std::size_t>(n));
  for (int s = 1; s + 1 < dlevels; ++s) {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 512), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index i = r.begin(); i != r.end(); ++i) {
        std::uint8_t& out = kind[static_cast<std::size_t>(i)];
        out = 0;
        const float v = std::abs(response(s, i));
        if (v < o.min_response || v == 0) continue;
        bool is_max = true;
        const int* nb = knn_index.data() + static_cast<std::size_t>(i) * knn_stride;
        for (int ls = s - 1; ls <= s + 1 && is_max; ++ls) {
          for (int q = 0; q < k; ++q) {
            const int j = nb[q];
            if (j == i && ls == s) continue;
            const float u = std::abs(response(ls, j));
            if (u > v || (u == v && (ls < s || (ls == s && j < i)))) {
              is_max = false;
              break;
            }
          }
        }
        if (!is_max) continue;
        const bool near_border =
            !border_distance.empty() && border_distance[static_cast<std::size_t>(i)] <
                                            static_cast<float>(o.border_margin) * sigma[static_cast<std::size_t>(s)];
        out = near_border ? 2 : 1;
      }
    });
    for (Eigen::Index i = 0; i < n; ++i) {
      const float v = std::abs(response(s, i));
      max_abs = std::max(max_abs, v);
      const std::uint8_t kd = kind[static_cast<std::size_t>(i)];
      if (kd != 0) (kd == 2 ? border_candidates : candidates).push_back({static_cast<int>(i), s, v});
    }
  }
  // A shape that is all border at this spacing (a thin blade, a wire) keeps its border extrema rather than none.
  if (candidates.empty()) candidates.swap(border_candidates);
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.response != b.response ? a.response > b.response
                                    : (a.level != b.level ? a.level < b.level : a.sample < b.sample);
  });
  std::vector<Candidate> kept;
  for (const Candidate& c : candidates) {
    if (o.max_keypoints > 0 && static_cast<int>(kept.size()) >= o.max_keypoints) break;
    const float sc = sigma[static_cast<std::size_t>(c.level)];
    bool suppressed = false;
    for (const Candidate& a : kept) {
      if (std::abs(a.level - c.level) > o.levels_per_octave) continue;
      const float radius = static_cast<float>(o.nms_radius) * std::max(sc, sigma[static_cast<std::size_t>(a.level)]);
      if ((samples.row(a.sample) - samples.row(c.sample)).squaredNorm() < radius * radius) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(c);
  }
  if (kept.empty())
    throw InputError(source, "",
                     "no keypoints: the largest scale-space response " + std::to_string(max_abs) +
                         " is below min_response " + std::to_string(o.min_response) + " or has no local maximum (" +
                         std::to_string(n) + " surface samples)");

  // Descriptors, over the denser sample set.
  const KdTree3f dense_tree(dense);
  const int m = static_cast<int>(kept.size());
  const int rb = o.radial_bins, eb = o.elevation_bins;
  SisiFeatures f;
  f.positions.resize(m, 3);
  f.normals.resize(m, 3);
  f.scales.resize(static_cast<std::size_t>(m));
  f.responses.resize(static_cast<std::size_t>(m));
  f.levels.resize(static_cast<std::size_t>(m));
  f.descriptors.setZero(m, rb * eb);
  f.spacing = h;
  f.samples = static_cast<int>(n);
  tbb::parallel_for(tbb::blocked_range<int>(0, m, 4), [&](const tbb::blocked_range<int>& r) {
    for (int a = r.begin(); a != r.end(); ++a) {
      const Candidate& c = kept[static_cast<std::size_t>(a)];
      const float sc = sigma[static_cast<std::size_t>(c.level)];
      const Eigen::Vector3f p = samples.row(c.sample).transpose();
      Eigen::Vector3f normal;
      describe_point(dense, dense_tree, p, sc, sample_normals.row(c.sample).transpose(), o, f.descriptors.row(a).data(),
                     normal);
      f.positions.row(a) = p.transpose();
      f.normals.row(a) = normal.transpose();
      f.scales[static_cast<std::size_t>(a)] = sc;
      f.responses[static_cast<std::size_t>(a)] = c.response;
      f.levels[static_cast<std::size_t>(a)] = c.level;
    }
  });
  // Dense descriptors: evenly spread samples, each at the scales of its nearest keypoints (distinct levels).
  if (o.dense_points > 0) {
    Points3f spread = thin_to_uniform(samples, o.dense_points);
    const KdTree3f keypoint_tree(f.positions);
    const int kk = std::min(o.dense_scales, m);
    std::vector<std::pair<Eigen::Index, int>> jobs;  // (spread point, keypoint whose scale it takes)
    std::vector<int> spread_sample(static_cast<std::size_t>(spread.rows()), 0);  // nearest sample of each
    {
      std::vector<int> idx(static_cast<std::size_t>(kk));
      std::vector<float> d2(static_cast<std::size_t>(kk));
      for (Eigen::Index i = 0; i < spread.rows(); ++i) {
        // Snap to the nearest sample so the point lies on the (unsmoothed) surface.
        int s0 = 0;
        float e0 = 0;
        if (tree.knn(spread.row(i).transpose(), 1, &s0, &e0) == 1) spread.row(i) = samples.row(s0);
        spread_sample[static_cast<std::size_t>(i)] = s0;
        const int found = keypoint_tree.knn(spread.row(i).transpose(), kk, idx.data(), d2.data());
        for (int q = 0; q < found; ++q) {
          bool seen = false;
          for (int r = 0; r < q; ++r)
            seen = seen || f.levels[static_cast<std::size_t>(idx[static_cast<std::size_t>(r)])] ==
                               f.levels[static_cast<std::size_t>(idx[static_cast<std::size_t>(q)])];
          if (!seen) jobs.emplace_back(i, idx[static_cast<std::size_t>(q)]);
        }
      }
    }
    const auto J = static_cast<Eigen::Index>(jobs.size());
    f.dense_positions.resize(J, 3);
    f.dense_scales.resize(static_cast<std::size_t>(J));
    f.dense_descriptors.setZero(J, rb * eb);
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, J, 8), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index j = r.begin(); j != r.end(); ++j) {
        const auto [i, kp] = jobs[static_cast<std::size_t>(j)];
        const float sc = f.scales[static_cast<std::size_t>(kp)];
        Eigen::Vector3f normal;
        describe_point(dense, dense_tree, spread.row(i).transpose(), sc,
                       sample_normals.row(spread_sample[static_cast<std::size_t>(i)]).transpose(), o,
                       f.dense_descriptors.row(j).data(), normal);
        f.dense_positions.row(j) = spread.row(i);
        f.dense_scales[static_cast<std::size_t>(j)] = sc;
      }
    });
  }
  return f;
}

// Features from samples thinned on a grid of side `side` (thinned further from `dense`); a grid that gives more
// than max_samples or fewer than min_samples falls back to that many samples by the count rule.
SisiFeatures features_from_grid_samples(const Points3f& samples, const Points3f& dense, float side,
                                        const SisiOptions& options, const std::string& source) {
  if (samples.rows() > options.max_samples || samples.rows() < options.min_samples)
    return features_from_samples(
        thin_to_uniform(dense, samples.rows() > options.max_samples ? options.max_samples : options.min_samples), dense,
        options, source);
  return features_from_samples(samples, dense, options, source, side);
}

}  // namespace

SisiFeatures compute_sisi_features(const TriangleMesh& mesh, const SisiOptions& options, Rng& rng,
                                   const std::string& source) {
  check_options(options);
  if (mesh.empty()) throw InputError(source, "", "empty mesh (no triangles): cannot compute features");
  // One area table for the area and both samplings (it was built three times).
  const SurfaceAreaTable table = surface_area_table(mesh);
  const double area = 0.5 * table.total;  // halving is exact: the sum of the halved areas
  if (!(area > 0) || !std::isfinite(area))
    throw InputError(source, "", "empty mesh (zero surface area): cannot compute features");
  const int os = options.descriptor_oversampling;
  if (options.spacing == 0) {
    const Points3f dense = sample_surface(mesh, table, os * options.samples, rng);
    return features_from_samples(thin_to_uniform(dense, options.samples), dense, options, source);
  }
  // Spacing from the shape's diameter: a pilot sample gives the diameter, then the surface is sampled so that
  // every voxel of side v gets about `os` samples (detector samples ≈ area / v²), kept within [min_samples,
  // max_samples].
  const Points3f pilot = sample_surface(mesh, table, os * 1000, rng);
  const float side = static_cast<float>(options.spacing) * point_set_diameter(pilot);
  if (!(side > 0)) throw InputError(source, "", "empty mesh (zero extent): cannot compute features");
  const double expected =
      std::clamp(area / (static_cast<double>(side) * side), static_cast<double>(options.min_samples),
                 static_cast<double>(options.max_samples));

  const Points3f dense = sample_surface(mesh, table, static_cast<int>(std::ceil(os * std::max(expected, 50.0))), rng);
  return features_from_grid_samples(thin_on_grid(dense, side), dense, side, options, source);
}

SisiFeatures compute_sisi_features(const PointCloud& cloud, const SisiOptions& options, Rng& /*rng*/,
                                   const std::string& source) {
  check_options(options);
  if (cloud.size() < options.min_points)
    throw InputError(source, "",
                     "point cloud too small for features: " + std::to_string(cloud.size()) + " points, need " +
                         std::to_string(options.min_points));
  const int os = options.descriptor_oversampling;
  if (options.spacing == 0) {
    const Points3f dense =
        cloud.size() > os * options.samples ? thin_to_uniform(cloud.points(), os * options.samples) : cloud.points();
    return features_from_samples(thin_to_uniform(dense, options.samples), dense, options, source);
  }
  // As for meshes: detector voxels of side v from the diameter, descriptor samples on a grid √os times finer.
  const float v = static_cast<float>(options.spacing) * point_set_diameter(cloud.points());
  if (!(v > 0)) throw InputError(source, "", "point cloud too small for features: all points coincide");
  const Points3f dense = thin_on_grid(cloud.points(), v / std::sqrt(static_cast<float>(os)));
  return features_from_grid_samples(thin_on_grid(dense, v), dense, v, options, source);
}

}  // namespace mrf3d

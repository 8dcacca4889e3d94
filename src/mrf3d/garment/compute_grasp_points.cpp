#include "mrf3d/garment/compute_grasp_points.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "mrf3d/garment/parameterize_mesh.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/geometry/sample_surface.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {
namespace {

int find_root(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i)
    i = parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
  return i;
}

// Charts of a corner-UV map: triangles joined across an edge whose two ends have the same UVs on both sides.
// Triangles with NaN UVs get chart -1.
std::vector<int> uv_charts(const Triangles3i& t, const CornerUVs& uv, int& charts) {
  const Eigen::Index m = t.rows();
  std::vector<int> parent(static_cast<std::size_t>(m));
  std::iota(parent.begin(), parent.end(), 0);
  struct Side {
    Eigen::Index face;
    Eigen::Vector2f uv_lo, uv_hi;
  };
  std::map<std::pair<int, int>, std::vector<Side>> edges;
  for (Eigen::Index f = 0; f < m; ++f) {
    if (!uv.row(3 * f).allFinite()) continue;
    for (int k = 0; k < 3; ++k) {
      const int a = t(f, k), b = t(f, (k + 1) % 3);
      const Eigen::Vector2f ua = uv.row(3 * f + k).transpose(), ub = uv.row(3 * f + (k + 1) % 3).transpose();
      edges[{std::min(a, b), std::max(a, b)}].push_back({f, a < b ? ua : ub, a < b ? ub : ua});
    }
  }
  for (const auto& [key, sides] : edges)
    for (std::size_t i = 1; i < sides.size(); ++i)
      for (std::size_t j = 0; j < i; ++j)
        if ((sides[i].uv_lo - sides[j].uv_lo).norm() < 1e-6f && (sides[i].uv_hi - sides[j].uv_hi).norm() < 1e-6f) {
          const int a = find_root(parent, static_cast<int>(sides[i].face));
          const int b = find_root(parent, static_cast<int>(sides[j].face));
          if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
        }
  std::vector<int> chart(static_cast<std::size_t>(m), -1);
  std::map<int, int> id;
  for (Eigen::Index f = 0; f < m; ++f) {
    if (!uv.row(3 * f).allFinite()) continue;
    const int r = find_root(parent, static_cast<int>(f));
    auto it = id.try_emplace(r, static_cast<int>(id.size())).first;
    chart[static_cast<std::size_t>(f)] = it->second;
  }
  charts = static_cast<int>(id.size());
  return chart;
}

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

}  // namespace

GraspPointResult compute_grasp_points(const GarmentMesh& garment, const GraspPointOptions& options) {
  const TriangleMesh& mesh = garment.mesh;
  if (mesh.empty()) throw Error("grasp points: the garment mesh has no triangles");
  if (!(options.spacing > 0) || !std::isfinite(options.spacing))
    throw Error("grasp points: spacing must be positive (got " + std::to_string(options.spacing) + ")");
  const double h = options.spacing;
  const Points3f& v = mesh.vertices();
  const Triangles3i& t = mesh.triangles();
  GraspPointResult out;
  double total_area = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    const Eigen::Vector3d a = v.row(t(f, 0)).cast<double>(), b = v.row(t(f, 1)).cast<double>(),
                          c = v.row(t(f, 2)).cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    total_area += area;
    centroid += area * (a + b + c) / 3.0;
  }
  if (total_area / (h * h) > 100000)
    throw Error("grasp points: spacing " + std::to_string(h) + " m gives more than 100000 samples on " +
                std::to_string(total_area) + " m² (is the spacing in metres?)");
  out.centre = (centroid / total_area).cast<float>();

  CornerUVs uv = garment.corner_uv;
  std::vector<int> chart;
  if (uv.rows() == 3 * t.rows()) {
    out.uv_source = "file";
    chart = uv_charts(t, uv, out.charts);
  } else {
    MeshParameterization p = parameterize_mesh(mesh);
    out.uv_source = "arap";
    uv = std::move(p.corner_uv);
    chart = uv_charts(t, uv, out.charts);
  }

  const KdTree3f tree(v);
  std::vector<GraspPoint> all;
  std::vector<char> taken(static_cast<std::size_t>(v.rows()), 0);
  auto take = [&](const Eigen::Vector3f& p, const Eigen::Vector2f& q, int c) {
    const int vi = tree.nearest(p).first;
    if (taken[static_cast<std::size_t>(vi)]) return;
    taken[static_cast<std::size_t>(vi)] = 1;
    all.push_back({vi, v.row(vi).transpose(), q, c});
  };

  // Per chart: scale to physical size, grid nodes inside UV triangles.
  std::vector<std::vector<Eigen::Index>> chart_faces(static_cast<std::size_t>(out.charts));
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    if (chart[static_cast<std::size_t>(f)] >= 0)
      chart_faces[static_cast<std::size_t>(chart[static_cast<std::size_t>(f)])].push_back(f);
  for (int c = 0; c < out.charts; ++c) {
    const auto& faces = chart_faces[static_cast<std::size_t>(c)];
    double a3 = 0, a2 = 0;
    Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
    for (Eigen::Index f : faces) {
      const Eigen::Vector3d a = v.row(t(f, 0)).cast<double>(), b = v.row(t(f, 1)).cast<double>(),
                            cc = v.row(t(f, 2)).cast<double>();
      a3 += 0.5 * (b - a).cross(cc - a).norm();
      const Eigen::Vector2d p0 = uv.row(3 * f).cast<double>(), p1 = uv.row(3 * f + 1).cast<double>(),
                            p2 = uv.row(3 * f + 2).cast<double>();
      a2 += 0.5 * std::abs(cross2(p1 - p0, p2 - p0));
      lo = lo.cwiseMin(p0).cwiseMin(p1).cwiseMin(p2);
      hi = hi.cwiseMax(p0).cwiseMax(p1).cwiseMax(p2);
    }
    if (!(a2 > 0) || !(a3 > 0)) continue;
    const double s = std::sqrt(a3 / a2);  // UV units → metres
    const Eigen::Vector2d lo_m = lo * s;
    // Nodes `h` apart, centred on the chart's box (half a spacing or less from its sides, never on them): a chart
    // W wide gets round(W / h) columns, at least one.
    const double w = (hi.x() - lo.x()) * s, hh = (hi.y() - lo.y()) * s;
    const long nx = std::max(1L, std::lround(w / h)), ny = std::max(1L, std::lround(hh / h));
    const Eigen::Vector2d origin = lo_m + 0.5 * Eigen::Vector2d(w - (nx - 1) * h, hh - (ny - 1) * h);
    std::vector<char> node_done(static_cast<std::size_t>(nx * ny), 0);
    for (Eigen::Index f : faces) {
      const Eigen::Vector2d p0 = uv.row(3 * f).cast<double>() * s, p1 = uv.row(3 * f + 1).cast<double>() * s,
                            p2 = uv.row(3 * f + 2).cast<double>() * s;
      const double det = cross2(p1 - p0, p2 - p0);
      if (std::abs(det) < 1e-18) continue;
      const Eigen::Vector2d tlo = p0.cwiseMin(p1).cwiseMin(p2), thi = p0.cwiseMax(p1).cwiseMax(p2);
      const long i0 = std::max(0L, static_cast<long>(std::ceil((tlo.x() - origin.x()) / h)));
      const long i1 = std::min(nx - 1, static_cast<long>(std::floor((thi.x() - origin.x()) / h)));
      const long j0 = std::max(0L, static_cast<long>(std::ceil((tlo.y() - origin.y()) / h)));
      const long j1 = std::min(ny - 1, static_cast<long>(std::floor((thi.y() - origin.y()) / h)));
      for (long j = j0; j <= j1; ++j)
        for (long i = i0; i <= i1; ++i) {
          char& done = node_done[static_cast<std::size_t>(j * nx + i)];
          if (done) continue;
          const Eigen::Vector2d q = origin + Eigen::Vector2d(i * h, j * h);
          const double b1 = cross2(q - p0, p2 - p0) / det, b2 = cross2(p1 - p0, q - p0) / det, b0 = 1 - b1 - b2;
          const double eps = -1e-9;
          if (b0 < eps || b1 < eps || b2 < eps) continue;
          done = 1;
          const Eigen::Vector3f p = (b0 * v.row(t(f, 0)).cast<double>() + b1 * v.row(t(f, 1)).cast<double>() +
                                     b2 * v.row(t(f, 2)).cast<double>())
                                        .transpose()
                                        .cast<float>();
          take(p, q.cast<float>(), c);
        }
    }
  }

  // Triangles in no chart (no UVs and not a disk): dart throwing on the surface.
  std::vector<Eigen::Index> rest;
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    if (chart[static_cast<std::size_t>(f)] < 0) rest.push_back(f);
  if (!rest.empty()) {
    if (out.uv_source == "arap") out.uv_source = out.charts > 0 ? "arap+surface" : "surface";
    Triangles3i rt(static_cast<Eigen::Index>(rest.size()), 3);
    for (std::size_t i = 0; i < rest.size(); ++i) rt.row(static_cast<Eigen::Index>(i)) = t.row(rest[i]);
    const TriangleMesh sub(v, rt);
    double area = 0;
    for (Eigen::Index f = 0; f < rt.rows(); ++f) {
      const Eigen::Vector3d a = v.row(rt(f, 0)).cast<double>(), b = v.row(rt(f, 1)).cast<double>(),
                            c = v.row(rt(f, 2)).cast<double>();
      area += 0.5 * (b - a).cross(c - a).norm();
    }
    Rng rng = derive_rng(options.seed, 0x67726173ULL);
    const int count = std::max(1, static_cast<int>(std::ceil(30 * area / (h * h))));
    const Points3f samples = sample_surface(sub, count, rng);
    // Random sequential packing of radius r leaves ~0.7 / r² points per m²: r = 0.84 h matches the grid's 1 / h².
    const double r2 = 0.84 * 0.84 * h * h;
    std::vector<Eigen::Vector3f> accepted;
    for (Eigen::Index i = 0; i < samples.rows(); ++i) {
      const Eigen::Vector3f p = samples.row(i).transpose();
      bool far = true;
      for (const Eigen::Vector3f& a : accepted)
        if ((a - p).squaredNorm() < r2) {
          far = false;
          break;
        }
      if (!far) continue;
      accepted.push_back(p);
      take(p, Eigen::Vector2f::Zero(), -1);  // no UV: (0, 0), chart -1
    }
  }
  out.all_points = static_cast<int>(all.size());
  if (options.symmetry == GraspSymmetry::quarter) {
    const float tol = static_cast<float>(h / 4);
    for (const GraspPoint& g : all)
      if (g.position.x() >= out.centre.x() - tol && g.position.z() >= out.centre.z() - tol) out.points.push_back(g);
  } else {
    out.points = std::move(all);
  }
  if (out.points.empty()) throw Error("grasp points: no grasp point found (spacing too large for the garment?)");
  return out;
}

}  // namespace mrf3d

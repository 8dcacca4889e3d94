#include "mrf3d/garment/read_garment_mesh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {

int find_root(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i) {
    parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
    i = parent[static_cast<std::size_t>(i)];
  }
  return i;
}

double triangle_area(const Points3f& v, const Triangles3i& t, Eigen::Index f) {
  const Eigen::Vector3d a = v.row(t(f, 0)).cast<double>().transpose();
  const Eigen::Vector3d b = v.row(t(f, 1)).cast<double>().transpose();
  const Eigen::Vector3d c = v.row(t(f, 2)).cast<double>().transpose();
  return 0.5 * (b - a).cross(c - a).norm();
}

}  // namespace

GarmentMesh prepare_garment_mesh(const TriangleMesh& in, const CornerUVs& uv, const GarmentMeshOptions& options,
                                 const std::string& source) {
  if (!(options.scale > 0) || !std::isfinite(options.scale))
    throw InputError(source, "--scale",
                     "scale to metres must be positive and finite (got " + std::to_string(options.scale) + ")");
  if (in.empty()) throw InputError(source, "", "mesh has no faces");
  const bool has_uv = uv.rows() == 3 * in.num_triangles();
  if (uv.rows() != 0 && !has_uv) throw Error(source + ": corner UV rows do not match the triangles");
  GarmentMesh out;
  out.file_vertices = static_cast<int>(in.num_vertices());
  out.file_triangles = static_cast<int>(in.num_triangles());

  // Scale (in double, then checked for overflow to inf).
  Points3f v = (in.vertices().cast<double>() * options.scale).cast<float>();
  if (!v.allFinite()) throw InputError(source, "", "non-finite vertex coordinate after scaling");
  const Eigen::Index nv = v.rows();

  // Weld coincident vertices: each vertex joins the lowest-index vertex within the tolerance.
  std::vector<int> weld(static_cast<std::size_t>(nv));
  std::iota(weld.begin(), weld.end(), 0);
  {
    const KdTree3f tree(v);
    const float tol = static_cast<float>(options.weld_tolerance);
    for (Eigen::Index i = 0; i < nv && tol > 0; ++i) {
      for (const auto& [j, d2] : tree.radius_search(v.row(i).transpose(), tol)) {
        (void)d2;
        if (j < i) {
          weld[static_cast<std::size_t>(i)] = find_root(weld, j);
          break;
        }
      }
    }
    for (Eigen::Index i = 0; i < nv; ++i) weld[static_cast<std::size_t>(i)] = find_root(weld, static_cast<int>(i));
  }
  for (Eigen::Index i = 0; i < nv; ++i) out.welded_vertices += weld[static_cast<std::size_t>(i)] != i;

  // Triangles on welded vertices; degenerate ones dropped.
  const Triangles3i& t0 = in.triangles();
  std::vector<Eigen::Index> kept_tri;
  kept_tri.reserve(static_cast<std::size_t>(t0.rows()));
  for (Eigen::Index f = 0; f < t0.rows(); ++f) {
    const int a = weld[static_cast<std::size_t>(t0(f, 0))], b = weld[static_cast<std::size_t>(t0(f, 1))],
              c = weld[static_cast<std::size_t>(t0(f, 2))];
    if (a == b || b == c || a == c)
      ++out.degenerate_triangles;
    else
      kept_tri.push_back(f);
  }
  if (kept_tri.empty()) throw InputError(source, "", "mesh has no non-degenerate faces");

  // Connected parts over welded vertices (union of triangle corners).
  std::vector<int> part(static_cast<std::size_t>(nv));
  std::iota(part.begin(), part.end(), 0);
  for (Eigen::Index f : kept_tri) {
    const int a = find_root(part, weld[static_cast<std::size_t>(t0(f, 0))]);
    for (int k = 1; k < 3; ++k) {
      const int b = find_root(part, weld[static_cast<std::size_t>(t0(f, k))]);
      if (a != b) part[static_cast<std::size_t>(b)] = a;
    }
  }
  std::unordered_map<int, double> part_area;
  Triangles3i tw(static_cast<Eigen::Index>(kept_tri.size()), 3);
  for (std::size_t i = 0; i < kept_tri.size(); ++i)
    for (int k = 0; k < 3; ++k)
      tw(static_cast<Eigen::Index>(i), k) = weld[static_cast<std::size_t>(t0(kept_tri[i], k))];
  double total = 0;
  for (Eigen::Index f = 0; f < tw.rows(); ++f) {
    const double a = triangle_area(v, tw, f);
    part_area[find_root(part, tw(f, 0))] += a;
    total += a;
  }
  out.parts = static_cast<int>(part_area.size());
  int best = -1;
  double best_area = -1;
  for (const auto& [p, a] : part_area)
    if (a > best_area || (a == best_area && p < best)) best = p, best_area = a;
  if (!(total > 0)) throw InputError(source, "", "mesh has zero surface area");
  out.dropped_area_fraction = 1.0 - best_area / total;
  if (best_area <= options.min_kept_area * total)
    throw InputError(source, "",
                     "mesh has " + std::to_string(out.parts) + " separate parts and the largest holds only " +
                         std::to_string(static_cast<int>(100 * best_area / total)) +
                         "% of the area (an unsewn pattern layout? a garment must be one connected piece)");

  // Compact the kept part.
  std::vector<int> new_index(static_cast<std::size_t>(nv), -1);
  std::vector<Eigen::Index> faces;
  for (Eigen::Index f = 0; f < tw.rows(); ++f)
    if (find_root(part, tw(f, 0)) == best) faces.push_back(f);
  Triangles3i tris(static_cast<Eigen::Index>(faces.size()), 3);
  int count = 0;
  for (std::size_t i = 0; i < faces.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      int& ni = new_index[static_cast<std::size_t>(tw(faces[i], k))];
      if (ni < 0) {
        ni = count++;
        out.file_vertex.push_back(tw(faces[i], k));
      }
      tris(static_cast<Eigen::Index>(i), k) = ni;
    }
  Points3f verts(count, 3);
  for (int i = 0; i < count; ++i) verts.row(i) = v.row(out.file_vertex[static_cast<std::size_t>(i)]);
  if (has_uv) {
    out.corner_uv.resize(3 * static_cast<Eigen::Index>(faces.size()), 2);
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const Eigen::Index f = kept_tri[static_cast<std::size_t>(faces[i])];
      for (int k = 0; k < 3; ++k) out.corner_uv.row(3 * static_cast<Eigen::Index>(i) + k) = uv.row(3 * f + k);
    }
  }
  const Eigen::Vector3f lo = verts.colwise().minCoeff(), hi = verts.colwise().maxCoeff();
  out.size = static_cast<double>((hi - lo).maxCoeff());
  out.area = best_area;
  if (out.size < options.min_size || out.size > options.max_size)
    throw InputError(source, "--scale",
                     "implausible garment size " + std::to_string(out.size) + " m after scaling by " +
                         std::to_string(options.scale) + " (expected " + std::to_string(options.min_size) + " to " +
                         std::to_string(options.max_size) + " m; is --scale right for the file's units?)");
  out.mesh = TriangleMesh(std::move(verts), std::move(tris));
  return out;
}

GarmentMesh read_garment_mesh(const std::filesystem::path& path, const GarmentMeshOptions& options) {
  TexturedTriangleMesh t = read_textured_triangle_mesh(path);
  return prepare_garment_mesh(t.mesh, t.corner_uv, options, path.string());
}

}  // namespace mrf3d

#include "mrf3d/garment/parameterize_mesh.h"

#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_parameterization/ARAP_parameterizer_3.h>
#include <CGAL/Surface_mesh_parameterization/parameterize.h>

#include <limits>
#include <numeric>

#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using Kernel = CGAL::Simple_cartesian<double>;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = Mesh::Vertex_index;
namespace SMP = CGAL::Surface_mesh_parameterization;
namespace PMP = CGAL::Polygon_mesh_processing;

int find_root(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i)
    i = parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
  return i;
}
}  // namespace

MeshParameterization parameterize_mesh(const TriangleMesh& mesh) {
  const Points3f& v = mesh.vertices();
  const Triangles3i& t = mesh.triangles();
  const int n = static_cast<int>(mesh.num_vertices());
  MeshParameterization out;
  out.corner_uv = CornerUVs::Constant(3 * t.rows(), 2, std::numeric_limits<float>::quiet_NaN());
  out.chart.assign(static_cast<std::size_t>(t.rows()), -1);
  std::vector<int> root(static_cast<std::size_t>(n));
  std::iota(root.begin(), root.end(), 0);
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int k = 1; k < 3; ++k) {
      const int a = find_root(root, t(f, 0)), b = find_root(root, t(f, k));
      if (a != b) root[static_cast<std::size_t>(b)] = a;
    }
  std::vector<std::vector<Eigen::Index>> part_faces;
  std::vector<int> part_of_root(static_cast<std::size_t>(n), -1);
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    int& p = part_of_root[static_cast<std::size_t>(find_root(root, t(f, 0)))];
    if (p < 0) {
      p = static_cast<int>(part_faces.size());
      part_faces.emplace_back();
    }
    part_faces[static_cast<std::size_t>(p)].push_back(f);
  }
  for (std::size_t p = 0; p < part_faces.size(); ++p) {
    Mesh sm;
    std::vector<int> local(static_cast<std::size_t>(n), -1);
    bool manifold = true;
    for (Eigen::Index f : part_faces[p]) {
      VertexIndex c[3];
      for (int k = 0; k < 3; ++k) {
        int& l = local[static_cast<std::size_t>(t(f, k))];
        if (l < 0) {
          l = static_cast<int>(sm.number_of_vertices());
          sm.add_vertex(Kernel::Point_3(v(t(f, k), 0), v(t(f, k), 1), v(t(f, k), 2)));
        }
        c[k] = VertexIndex(static_cast<Mesh::size_type>(l));
      }
      if (sm.add_face(c[0], c[1], c[2]) == Mesh::null_face()) manifold = false;
    }
    // A disk: one border loop and Euler characteristic V - E + F = 1.
    std::vector<Mesh::Halfedge_index> borders;
    PMP::extract_boundary_cycles(sm, std::back_inserter(borders));
    const long chi = static_cast<long>(sm.number_of_vertices()) - static_cast<long>(sm.number_of_edges()) +
                     static_cast<long>(sm.number_of_faces());
    if (!manifold || borders.size() != 1 || chi != 1) {
      out.failed_parts.push_back(static_cast<int>(p));
      continue;
    }
    auto uvmap = sm.add_property_map<VertexIndex, Kernel::Point_2>("v:uv").first;
    const Mesh::Halfedge_index bhd = PMP::longest_border(sm).first;
    if (SMP::parameterize(sm, SMP::ARAP_parameterizer_3<Mesh>(), bhd, uvmap) != SMP::OK) {
      out.failed_parts.push_back(static_cast<int>(p));
      continue;
    }
    const int chart = out.charts++;
    for (Eigen::Index f : part_faces[p]) {
      out.chart[static_cast<std::size_t>(f)] = chart;
      for (int k = 0; k < 3; ++k) {
        const Kernel::Point_2 q =
            uvmap[VertexIndex(static_cast<Mesh::size_type>(local[static_cast<std::size_t>(t(f, k))]))];
        out.corner_uv(3 * f + k, 0) = static_cast<float>(q.x());
        out.corner_uv(3 * f + k, 1) = static_cast<float>(q.y());
      }
    }
  }
  return out;
}

}  // namespace mrf3d

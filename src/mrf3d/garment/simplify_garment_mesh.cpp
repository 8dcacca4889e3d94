#include "mrf3d/garment/simplify_garment_mesh.h"

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Count_stop_predicate.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>

#include <numeric>

#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using Kernel = CGAL::Simple_cartesian<double>;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = Mesh::Vertex_index;
namespace SMS = CGAL::Surface_mesh_simplification;
}  // namespace

SimplifiedMesh simplify_garment_mesh(const TriangleMesh& mesh, int max_vertices) {
  if (max_vertices < 4) throw Error("simplify: max_vertices must be at least 4");
  SimplifiedMesh out;
  const int n = static_cast<int>(mesh.num_vertices());
  if (n <= max_vertices) {
    out.mesh = mesh;
    out.to_rest.resize(static_cast<std::size_t>(n));
    std::iota(out.to_rest.begin(), out.to_rest.end(), 0);
    return out;
  }
  const Points3f& v = mesh.vertices();
  Mesh sm;
  for (int i = 0; i < n; ++i) sm.add_vertex(Kernel::Point_3(v(i, 0), v(i, 1), v(i, 2)));
  for (Eigen::Index f = 0; f < mesh.num_triangles(); ++f)
    sm.add_face(VertexIndex(static_cast<Mesh::size_type>(mesh.triangles()(f, 0))),
                VertexIndex(static_cast<Mesh::size_type>(mesh.triangles()(f, 1))),
                VertexIndex(static_cast<Mesh::size_type>(mesh.triangles()(f, 2))));
  for (VertexIndex vi : sm.vertices())
    if (sm.is_isolated(vi)) sm.remove_vertex(vi);
  sm.collect_garbage();
  // Edges ≈ 3 × vertices on a closed surface, a little less with borders: stop at 3 × target edges.
  const std::size_t n_before = sm.number_of_vertices();
  const std::size_t target_edges =
      sm.number_of_edges() * static_cast<std::size_t>(max_vertices) / std::max<std::size_t>(1, n_before);
  SMS::Count_stop_predicate<Mesh> stop(target_edges);
  SMS::edge_collapse(sm, stop);
  sm.collect_garbage();
  Points3f p(static_cast<Eigen::Index>(sm.number_of_vertices()), 3);
  for (VertexIndex vi : sm.vertices()) {
    const Kernel::Point_3& q = sm.point(vi);
    p.row(static_cast<Eigen::Index>(vi.idx())) << static_cast<float>(q.x()), static_cast<float>(q.y()),
        static_cast<float>(q.z());
  }
  Triangles3i t(static_cast<Eigen::Index>(sm.number_of_faces()), 3);
  Eigen::Index row = 0;
  for (Mesh::Face_index f : sm.faces()) {
    int k = 0;
    for (VertexIndex vi : CGAL::vertices_around_face(sm.halfedge(f), sm)) t(row, k++) = static_cast<int>(vi.idx());
    ++row;
  }
  if (t.rows() == 0) throw Error("simplify: nothing left after edge collapse");
  const KdTree3f tree(v);
  out.to_rest.resize(static_cast<std::size_t>(p.rows()));
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    out.to_rest[static_cast<std::size_t>(i)] = tree.nearest(p.row(i).transpose()).first;
  out.mesh = TriangleMesh(std::move(p), std::move(t));
  return out;
}

}  // namespace mrf3d

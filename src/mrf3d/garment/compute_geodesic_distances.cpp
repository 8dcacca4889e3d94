#include "mrf3d/garment/compute_geodesic_distances.h"

#include <CGAL/Heat_method_3/Surface_mesh_geodesic_distances_3.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>

#include <limits>
#include <numeric>

#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
using Kernel = CGAL::Simple_cartesian<double>;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using VertexIndex = Mesh::Vertex_index;
using Solver = CGAL::Heat_method_3::Surface_mesh_geodesic_distances_3<Mesh, CGAL::Heat_method_3::Intrinsic_Delaunay>;

int find_root(std::vector<int>& parent, int i) {
  while (parent[static_cast<std::size_t>(i)] != i)
    i = parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])];
  return i;
}
}  // namespace

struct GeodesicDistances::Impl {
  struct Part {
    Mesh mesh;                       // the part as a CGAL surface
    std::vector<int> global;         // part vertex → mesh vertex
    std::unique_ptr<Solver> solver;  // heat-method precomputation
  };
  std::vector<Part> parts;   // connected parts with at least one face
  std::vector<int> part_of;  // mesh vertex → part, or -1 (isolated)
  std::vector<int> local;    // mesh vertex → vertex index within its part
  int num_vertices = 0;      // mesh vertices
};

GeodesicDistances::GeodesicDistances(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  if (mesh.empty()) throw Error("geodesic distances: mesh has no triangles");
  const Points3f& v = mesh.vertices();
  const Triangles3i& t = mesh.triangles();
  const int n = static_cast<int>(mesh.num_vertices());
  impl_->num_vertices = n;
  // Pass 1: which faces a manifold surface accepts (CGAL refuses faces that would make it non-manifold).
  std::vector<char> accepted(static_cast<std::size_t>(t.rows()), 0);
  {
    Mesh scratch;
    scratch.reserve(static_cast<Mesh::size_type>(n), 0, 0);
    for (int i = 0; i < n; ++i) scratch.add_vertex(Kernel::Point_3(v(i, 0), v(i, 1), v(i, 2)));
    for (Eigen::Index f = 0; f < t.rows(); ++f) {
      const bool ok = t(f, 0) != t(f, 1) && t(f, 1) != t(f, 2) && t(f, 0) != t(f, 2) &&
                      scratch.add_face(VertexIndex(static_cast<Mesh::size_type>(t(f, 0))),
                                       VertexIndex(static_cast<Mesh::size_type>(t(f, 1))),
                                       VertexIndex(static_cast<Mesh::size_type>(t(f, 2)))) != Mesh::null_face();
      accepted[static_cast<std::size_t>(f)] = ok;
      skipped_ += !ok;
    }
  }
  // Pass 2: connected parts of the accepted faces, each its own surface (vertices of no accepted face stay out:
  // their distance is +infinity, as for vertices of another part).
  std::vector<int> root(static_cast<std::size_t>(n));
  std::iota(root.begin(), root.end(), 0);
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    if (accepted[static_cast<std::size_t>(f)])
      for (int k = 1; k < 3; ++k) {
        const int a = find_root(root, t(f, 0)), b = find_root(root, t(f, k));
        if (a != b) root[static_cast<std::size_t>(b)] = a;
      }
  impl_->part_of.assign(static_cast<std::size_t>(n), -1);
  impl_->local.assign(static_cast<std::size_t>(n), -1);
  std::vector<int> part_of_root(static_cast<std::size_t>(n), -1);
  for (Eigen::Index f = 0; f < t.rows(); ++f) {
    if (!accepted[static_cast<std::size_t>(f)]) continue;
    const int r = find_root(root, t(f, 0));
    int& p = part_of_root[static_cast<std::size_t>(r)];
    if (p < 0) {
      p = static_cast<int>(impl_->parts.size());
      impl_->parts.emplace_back();
    }
    Impl::Part& part = impl_->parts[static_cast<std::size_t>(p)];
    VertexIndex c[3];
    for (int k = 0; k < 3; ++k) {
      const int g = t(f, k);
      if (impl_->part_of[static_cast<std::size_t>(g)] < 0) {
        impl_->part_of[static_cast<std::size_t>(g)] = p;
        impl_->local[static_cast<std::size_t>(g)] = static_cast<int>(part.global.size());
        part.global.push_back(g);
        part.mesh.add_vertex(Kernel::Point_3(v(g, 0), v(g, 1), v(g, 2)));
      }
      c[k] = VertexIndex(static_cast<Mesh::size_type>(impl_->local[static_cast<std::size_t>(g)]));
    }
    if (part.mesh.add_face(c[0], c[1], c[2]) == Mesh::null_face())
      throw Error("geodesic distances: internal error, a face accepted once was refused");
  }
  for (Impl::Part& part : impl_->parts) part.solver = std::make_unique<Solver>(part.mesh);
}

GeodesicDistances::~GeodesicDistances() = default;

std::vector<double> GeodesicDistances::from(int source) const {
  if (source < 0 || source >= impl_->num_vertices)
    throw Error("geodesic distances: source vertex " + std::to_string(source) + " out of range (mesh has " +
                std::to_string(impl_->num_vertices) + " vertices)");
  std::vector<double> d(static_cast<std::size_t>(impl_->num_vertices), std::numeric_limits<double>::infinity());
  const int p = impl_->part_of[static_cast<std::size_t>(source)];
  if (p < 0) {
    d[static_cast<std::size_t>(source)] = 0;
    return d;
  }
  Impl::Part& part = impl_->parts[static_cast<std::size_t>(p)];
  auto dist = part.mesh.add_property_map<VertexIndex, double>("v:mrf3d_distance", 0).first;
  part.solver->clear_sources();
  part.solver->add_source(VertexIndex(static_cast<Mesh::size_type>(impl_->local[static_cast<std::size_t>(source)])));
  part.solver->estimate_geodesic_distances(dist);
  for (std::size_t i = 0; i < part.global.size(); ++i)
    d[static_cast<std::size_t>(part.global[i])] = dist[VertexIndex(static_cast<Mesh::size_type>(i))];
  part.mesh.remove_property_map(dist);
  return d;
}

std::vector<double> compute_geodesic_distances(const TriangleMesh& mesh, int source) {
  return GeodesicDistances(mesh).from(source);
}

}  // namespace mrf3d

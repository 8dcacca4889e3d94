#include "mrf3d/garment/simulate_hanging_garment.h"

// Bullet's headers are not warning-clean (unused parameters, old-style casts): included as system headers.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wdeprecated-copy"
#pragma GCC diagnostic ignored "-Wclass-memaccess"
#pragma GCC diagnostic ignored "-Wunused-variable"
#pragma GCC diagnostic ignored "-Wunused-but-set-variable"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletDynamics/ConstraintSolver/btSequentialImpulseConstraintSolver.h>
#include <BulletSoftBody/btSoftBody.h>
#include <BulletSoftBody/btSoftBodyHelpers.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#include <BulletSoftBody/btSoftRigidDynamicsWorld.h>

#include <Eigen/Geometry>
#pragma GCC diagnostic pop

#include <time.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "mrf3d/util/error.h"
#include "mrf3d/util/random.h"

namespace mrf3d {

HangingSimulationResult simulate_hanging_garment(const TriangleMesh& mesh, int grasp_vertex, const GarmentMaterial& m,
                                                 const HangingSimulationOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto thread_cpu = [] {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  const double cpu0 = thread_cpu();
  const int n = static_cast<int>(mesh.num_vertices());
  if (mesh.empty()) throw Error("hanging simulation: mesh has no triangles");
  if (grasp_vertex < 0 || grasp_vertex >= n)
    throw Error("hanging simulation: grasp vertex " + std::to_string(grasp_vertex) + " out of range (" +
                std::to_string(n) + " vertices)");
  auto unit = [](float x) { return x >= 0 && x <= 1; };
  if (!(m.stretch_stiffness > 0) || !unit(m.stretch_stiffness) || !unit(m.bending_stiffness) || !unit(m.damping) ||
      !(m.friction >= 0) || !(m.mass_per_area > 0) || !std::isfinite(m.mass_per_area))
    throw Error("hanging simulation: material '" + m.name +
                "' needs stretch in (0,1], bending and damping in [0,1], friction >= 0, mass per area > 0");
  if (!(o.time_step > 0) || o.max_steps < 1 || o.settle_steps < 1 || o.solver_iterations < 1)
    throw Error("hanging simulation: bad integration options");

  // Start positions: the rest mesh with the held vertex at the origin, plus a small seeded jitter.
  const Points3f& v = mesh.vertices();
  Rng rng = derive_rng(o.seed, static_cast<std::uint64_t>(grasp_vertex));
  std::uniform_real_distribution<double> jit(-o.jitter, o.jitter);
  std::vector<btScalar> xyz(static_cast<std::size_t>(3 * n));
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k)
      xyz[static_cast<std::size_t>(3 * i + k)] =
          static_cast<btScalar>(v(i, k) - v(grasp_vertex, k) + (i == grasp_vertex ? 0.0 : jit(rng)));
  std::vector<int> tris(mesh.triangles().data(), mesh.triangles().data() + 3 * mesh.num_triangles());
  double area = 0;
  for (Eigen::Index f = 0; f < mesh.num_triangles(); ++f) {
    const Eigen::Vector3d a = v.row(tris[3 * f]).cast<double>(), b = v.row(tris[3 * f + 1]).cast<double>(),
                          c = v.row(tris[3 * f + 2]).cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }

  // One world per simulation: no shared state, so simulations run in parallel.
  btSoftBodyRigidBodyCollisionConfiguration config;
  btCollisionDispatcher dispatcher(&config);
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btSoftRigidDynamicsWorld world(&dispatcher, &broadphase, &solver, &config);
  const btVector3 gravity(0, 0, static_cast<btScalar>(-9.81));
  world.setGravity(gravity);
  btSoftBodyWorldInfo& info = world.getWorldInfo();
  info.m_gravity = gravity;
  info.air_density = 0;
  info.water_density = 0;
  info.m_sparsesdf.Initialize();

  // CreateFromTriMesh keeps the vertex order (node i = vertex i) and adds one link per edge; no random constraint
  // order (Bullet's randomisation uses the global rand(), which is neither seeded by us nor thread-safe).
  std::unique_ptr<btSoftBody> body(btSoftBodyHelpers::CreateFromTriMesh(info, xyz.data(), tris.data(),
                                                                        static_cast<int>(mesh.num_triangles()), false));
  if (body->m_nodes.size() != n) throw Error("hanging simulation: mesh has unreferenced vertices");
  btSoftBody::Material* stretch = body->m_materials[0];
  stretch->m_kLST = m.stretch_stiffness;
  stretch->m_kAST = m.stretch_stiffness;
  if (m.bending_stiffness > 0) {
    btSoftBody::Material* bend = body->appendMaterial();
    bend->m_kLST = m.bending_stiffness;
    bend->m_kAST = m.bending_stiffness;
    body->generateBendingConstraints(2, bend);
  }
  body->m_cfg.piterations = o.solver_iterations;
  body->m_cfg.kDP = m.damping;
  body->m_cfg.kDF = m.friction;
  // Self-collision: Bullet resolves soft-soft contacts between clusters (convex node groups); cloth then needs
  // many clusters and costs several times the plain step, and cluster contacts can snag thin layers. Off by
  // default: a hanging garment mostly stretches away from itself; layers that touch may pass through each other.
  if (o.self_collision) {
    body->m_cfg.collisions =
        btSoftBody::fCollision::SDF_RS | btSoftBody::fCollision::CL_SS | btSoftBody::fCollision::CL_SELF;
    body->generateClusters(std::max(16, n / 16));
    body->getCollisionShape()->setMargin(0.005f);
  }
  body->setTotalMass(static_cast<btScalar>(area * m.mass_per_area), true);
  body->setMass(grasp_vertex, 0);  // pinned: the gripper holds it
  world.addSoftBody(body.get());

  HangingSimulationResult out;
  int calm = 0;
  const double limit2 = o.settle_speed * o.settle_speed;
  for (out.steps = 1; out.steps <= o.max_steps; ++out.steps) {
    world.stepSimulation(static_cast<btScalar>(o.time_step), 0, static_cast<btScalar>(o.time_step));
    double vmax2 = 0;
    for (int i = 0; i < n; ++i) vmax2 = std::max(vmax2, static_cast<double>(body->m_nodes[i].m_v.length2()));
    if (!std::isfinite(vmax2)) {
      world.removeSoftBody(body.get());
      throw Error("hanging simulation: diverged (non-finite velocities) at step " + std::to_string(out.steps) +
                  " with material '" + m.name + "'");
    }
    out.final_speed = std::sqrt(vmax2);
    calm = vmax2 < limit2 ? calm + 1 : 0;
    if (calm >= o.settle_steps) break;
  }
  world.removeSoftBody(body.get());
  if (calm < o.settle_steps)
    throw Error("hanging simulation: did not settle within " + std::to_string(o.max_steps) +
                " steps (largest vertex speed " + std::to_string(out.final_speed) + " m/s, threshold " +
                std::to_string(o.settle_speed) + " m/s; grasp vertex " + std::to_string(grasp_vertex) + ", material '" +
                m.name + "')");
  Points3f p(n, 3);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) p(i, k) = static_cast<float>(body->m_nodes[i].m_x[k]);
  if (!p.allFinite()) throw Error("hanging simulation: diverged (non-finite positions)");
  out.mesh = TriangleMesh(std::move(p), mesh.triangles());
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.cpu_seconds = thread_cpu() - cpu0;
  return out;
}

}  // namespace mrf3d

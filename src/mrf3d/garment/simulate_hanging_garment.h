#pragma once
// The stationary state of a garment hanging from one vertex under gravity (seed §4.4.1), with Bullet's soft-body
// cloth (btSoftBody from the triangle mesh in a btSoftRigidDynamicsWorld of its own).
#include <cstdint>

#include "mrf3d/garment/garment_database.h"

namespace mrf3d {

// Integration and stopping rule.
struct HangingSimulationOptions {
  double time_step = 1.0 / 240;  // fixed step [s]
  int solver_iterations = 10;    // Bullet position-solver iterations per step (cloth stretch under its weight)
  double settle_speed = 0.01;    // stationary when the largest vertex speed stays below this [m/s] ...
  int settle_steps = 60;         // ... for this many consecutive steps
  int max_steps = 20000;         // a run not stationary by then is an error (Error, no entry)
  bool self_collision = false;   // Bullet cluster self-collision (CL_SS | CL_SELF): several times slower, see .cpp
  double jitter = 1e-3;          // seeded uniform perturbation of the start positions [m] (breaks symmetry)
  std::uint64_t seed = 0;        // seed of the perturbation
};

// A settled state.
struct HangingSimulationResult {
  TriangleMesh mesh;       // settled vertices (same triangles), metres, held vertex at the origin, gravity −z
  int steps = 0;           // steps simulated
  double seconds = 0;      // wall time
  double cpu_seconds = 0;  // CPU time of the simulating thread (the wall time also counts waiting on a busy machine)
  double final_speed = 0;  // largest vertex speed at the end [m/s]
};

// mesh: the simulation mesh at rest (metres); grasp_vertex: the held vertex (pinned, mass 0, at the origin);
// material: stiffness / friction / mass per area / damping.
// Throws mrf3d::Error for a vertex out of range or bad material values, when the state is not stationary within
// max_steps ("did not settle"), and when the simulation diverges (non-finite positions).
HangingSimulationResult simulate_hanging_garment(const TriangleMesh& mesh, int grasp_vertex,
                                                 const GarmentMaterial& material,
                                                 const HangingSimulationOptions& options);

}  // namespace mrf3d

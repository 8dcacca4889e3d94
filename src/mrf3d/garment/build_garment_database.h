#pragma once
// Builds (or resumes) the simulated database of one garment: every (grasp point, material) pair hanging under
// gravity, simulated in parallel (TBB, one Bullet world per entry), each entry written to disk as it finishes.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/simulate_hanging_garment.h"

namespace mrf3d {

// What to simulate.
struct GarmentDatabaseOptions {
  std::string garment;                     // garment name
  std::string category;                    // category label
  std::vector<GarmentMaterial> materials;  // material settings (unique names)
  HangingSimulationOptions simulation;     // integration and stopping rule (its seed is the run's seed)
  int max_sim_vertices = 3000;             // larger rest meshes are coarsened first (simplify_garment_mesh)
  int limit = 0;                           // simulate at most this many new entries in this run (0 = all)
};

// What a run did.
struct GarmentDatabaseReport {
  int entries_total = 0;              // grasp points × materials
  int already_present = 0;            // found on disk and skipped (resume)
  int simulated = 0;                  // simulated in this run
  int failed = 0;                     // did not settle / diverged (no entry written)
  int sim_vertices = 0;               // vertices of the simulation mesh
  double mean_seconds = 0;            // mean wall time per simulated entry
  double max_seconds = 0;             // longest entry
  double mean_cpu_seconds = 0;        // mean CPU time per simulated entry (independent of machine load)
  double mean_steps = 0;              // mean settle steps of the simulated entries
  int max_steps = 0;                  // most settle steps
  std::vector<std::string> failures;  // one message per failed entry
};

// rest_mesh: metres; grasp_points: from compute_grasp_points; dir: the database folder (created; when it already
// holds a database of the same garment, rest mesh and grasp points, its entries are kept and skipped). Every
// entry seed is derive_rng(simulation.seed, entry index), so results do not depend on the thread count.
// progress() is called once per finished entry (from worker threads). An entry that does not settle or diverges
// is not written; it is counted in report.failed with its message (the CLI then exits 1), the others are kept.
// Throws mrf3d::InputError when dir holds another garment's database, mrf3d::Error for no materials / points.
GarmentDatabaseReport build_garment_database(const TriangleMesh& rest_mesh, const std::vector<GraspPoint>& grasp_points,
                                             const GarmentDatabaseOptions& options, const std::filesystem::path& dir,
                                             const std::function<void()>& progress = {});

// Materials for the CLI: "default" (default_garment_materials), or a comma-separated list whose items are default
// names ("soft") or "name:stretch:bending:friction:mass_per_area[:damping]". Throws mrf3d::UsageError.
std::vector<GarmentMaterial> parse_garment_materials(const std::string& spec);

}  // namespace mrf3d

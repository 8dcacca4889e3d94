#include "mrf3d/garment/build_garment_database.h"

#include <tbb/parallel_for.h>

#include <mutex>
#include <set>
#include <sstream>

#include "mrf3d/garment/simplify_garment_mesh.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace fs = std::filesystem;

std::vector<GarmentMaterial> parse_garment_materials(const std::string& spec) {
  const std::vector<GarmentMaterial> defaults = default_garment_materials();
  if (spec == "default") return defaults;
  std::vector<GarmentMaterial> out;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    if (item.find(':') == std::string::npos) {
      bool found = false;
      for (const GarmentMaterial& m : defaults)
        if (m.name == item) out.push_back(m), found = true;
      if (!found) throw UsageError("--materials: unknown material '" + item + "' (defaults: soft, medium, stiff)");
      continue;
    }
    std::vector<std::string> f;
    std::stringstream is(item);
    std::string tok;
    while (std::getline(is, tok, ':')) f.push_back(tok);
    if (f.size() != 5 && f.size() != 6)
      throw UsageError("--materials: '" + item + "' is not name:stretch:bending:friction:mass_per_area[:damping]");
    try {
      GarmentMaterial m{f[0], std::stof(f[1]), std::stof(f[2]), std::stof(f[3]), std::stof(f[4])};
      if (f.size() == 6) m.damping = std::stof(f[5]);
      out.push_back(m);
    } catch (const std::exception&) {
      throw UsageError("--materials: '" + item + "' has a value that is not a number");
    }
  }
  if (out.empty()) throw UsageError("--materials: no material given");
  std::set<std::string> names;
  for (const GarmentMaterial& m : out)
    if (!names.insert(m.name).second) throw UsageError("--materials: material '" + m.name + "' given twice");
  return out;
}

GarmentDatabaseReport build_garment_database(const TriangleMesh& rest_mesh, const std::vector<GraspPoint>& grasp_points,
                                             const GarmentDatabaseOptions& options, const fs::path& dir,
                                             const std::function<void()>& progress) {
  if (options.materials.empty()) throw Error("garment database: no materials");
  if (grasp_points.empty()) throw Error("garment database: no grasp points");
  GarmentDatabase db(options.garment, options.category, rest_mesh, grasp_points);
  const SimplifiedMesh sim = simplify_garment_mesh(rest_mesh, options.max_sim_vertices);
  const bool coarse = sim.mesh.num_vertices() != rest_mesh.num_vertices();
  if (coarse) db.set_simulation_mesh(sim.mesh, sim.to_rest);

  // Resume: an existing database must be the same garment, rest mesh and grasp points.
  if (fs::exists(dir / "garment_db.json")) {
    GarmentDatabase old = GarmentDatabase::load(dir);
    bool same = old.garment() == db.garment() && old.category() == db.category() &&
                old.rest_mesh().num_vertices() == rest_mesh.num_vertices() &&
                old.rest_mesh().num_triangles() == rest_mesh.num_triangles() &&
                old.grasp_points().size() == grasp_points.size() &&
                old.sim_rest_mesh().num_vertices() == db.sim_rest_mesh().num_vertices();
    for (std::size_t i = 0; same && i < grasp_points.size(); ++i)
      same = old.grasp_points()[i].vertex == grasp_points[i].vertex;
    if (!same)
      throw InputError(dir.string(), "",
                       "holds a database of another garment, rest mesh or grasp-point list (garment '" + old.garment() +
                           "'); use a new --out folder");
    db = std::move(old);
  }

  // Grasp vertex on the simulation mesh: the nearest simulation vertex to the rest grasp point.
  std::vector<int> sim_grasp(grasp_points.size());
  {
    const KdTree3f tree(sim.mesh.vertices());
    for (std::size_t i = 0; i < grasp_points.size(); ++i) sim_grasp[i] = tree.nearest(grasp_points[i].position).first;
  }

  GarmentDatabaseReport report;
  report.sim_vertices = static_cast<int>(sim.mesh.num_vertices());
  struct Task {
    int grasp, material, index;
  };
  std::vector<Task> todo;
  const int nm = static_cast<int>(options.materials.size());
  for (int g = 0; g < static_cast<int>(grasp_points.size()); ++g)
    for (int m = 0; m < nm; ++m) {
      ++report.entries_total;
      if (db.find(g, options.materials[static_cast<std::size_t>(m)].name)) {
        ++report.already_present;
        continue;
      }
      if (options.limit > 0 && static_cast<int>(todo.size()) >= options.limit) continue;
      todo.push_back({g, m, g * nm + m});
    }
  fs::create_directories(dir);
  if (!fs::exists(dir / "garment_db.json")) db.save(dir);  // the index, rest mesh and sim mesh, no entries yet

  std::mutex mutex;
  double sum_seconds = 0, sum_steps = 0, sum_cpu = 0;
  tbb::parallel_for(std::size_t{0}, todo.size(), std::size_t{1}, [&](std::size_t k) {
    const Task& task = todo[k];
    const GarmentMaterial& material = options.materials[static_cast<std::size_t>(task.material)];
    HangingSimulationOptions so = options.simulation;
    so.seed = options.simulation.seed * 1000003ULL + static_cast<std::uint64_t>(task.index);
    try {
      HangingSimulationResult r =
          simulate_hanging_garment(sim.mesh, sim_grasp[static_cast<std::size_t>(task.grasp)], material, so);
      GarmentDatabaseEntry e;
      e.garment = options.garment;
      e.category = options.category;
      e.grasp_index = task.grasp;
      e.grasp_vertex = grasp_points[static_cast<std::size_t>(task.grasp)].vertex;
      e.material = material;
      e.hanging_mesh = r.mesh;
      e.settle_steps = r.steps;
      e.seconds = r.seconds;
      std::lock_guard<std::mutex> lock(mutex);
      db.add(std::move(e));
      db.save_entry(dir, db.size() - 1);
      ++report.simulated;
      sum_seconds += r.seconds;
      sum_cpu += r.cpu_seconds;
      sum_steps += r.steps;
      report.max_seconds = std::max(report.max_seconds, r.seconds);
      report.max_steps = std::max(report.max_steps, r.steps);
    } catch (const Error& err) {
      std::lock_guard<std::mutex> lock(mutex);
      ++report.failed;
      report.failures.push_back("grasp " + std::to_string(task.grasp) + ", material " + material.name + ": " +
                                err.what());
    }
    if (progress) progress();
  });
  if (report.simulated > 0) {
    report.mean_seconds = sum_seconds / report.simulated;
    report.mean_steps = sum_steps / report.simulated;
    report.mean_cpu_seconds = sum_cpu / report.simulated;
  }
  return report;
}

}  // namespace mrf3d

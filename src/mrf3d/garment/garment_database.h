#pragma once
// GarmentDatabase: the simulated hanging states of one garment (seed §4.4.1), one entry per (grasp point, material).
//
// Frames and units. The rest mesh is in metres, in the garment file's own frame (after --scale). Every entry's
// hanging_mesh is the settled state in metres in a world frame with the HELD POINT AT THE ORIGIN and GRAVITY ALONG
// −z (so the garment hangs below z = 0 and its centre of mass lies on the z axis, up to the settle tolerance).
// hanging_mesh may be a coarsened copy of the rest mesh (see sim_to_rest): the simulation runs on at most a few
// thousand vertices.
//
// On disk (save/load), a folder:
//   dir/garment_db.json   {"format": "mrf3d-garment-db", "version": 1, garment, category, rest_mesh file, grasp
//                          points, the entries' metadata (file, grasp, material, settle steps, seconds)}
//   dir/rest.ply          the rest mesh (binary PLY)
//   dir/sim_rest.ply      the simulation mesh at rest (rest frame), when it differs from the rest mesh
//   dir/entries/*.ply     one binary PLY per entry (its hanging_mesh)
// Every file is written atomically (temp + rename) and the index is rewritten after each entry file, so an
// interrupted run leaves only whole entries listed; entry files that the index does not list are ignored by load()
// and overwritten when the run resumes.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "mrf3d/geometry/eigen_types.h"
#include "mrf3d/geometry/triangle_mesh.h"

namespace mrf3d {

// One simulation setting of the cloth.
struct GarmentMaterial {
  std::string name;         // label, unique within a database ("default", "stiff", ...)
  float stretch_stiffness;  // Bullet linear stiffness of the edge springs, in (0, 1]
  float bending_stiffness;  // Bullet linear stiffness of the bending (distance-2) links, in [0, 1]
  float friction;           // dynamic friction coefficient (contacts; only acts with self-collision)
  float mass_per_area;      // kg/m²
  float damping = 0.05f;    // Bullet velocity damping coefficient kDP, in [0, 1]
};

// The materials of `--materials default`: three settings from soft knit to stiff denim.
std::vector<GarmentMaterial> default_garment_materials();

// A candidate grasp point on the rest mesh.
struct GraspPoint {
  int vertex;                // rest-mesh vertex index
  Eigen::Vector3f position;  // its position on the rest mesh [m]
  Eigen::Vector2f uv;        // the sample in the physical-size UV plane [m] (chart-local)
  int chart;                 // UV chart (connected UV part) the sample was drawn on
};

// One simulated hanging state.
struct GarmentDatabaseEntry {
  std::string garment;        // garment name (e.g. "sweater")
  std::string category;       // category (e.g. "sweater", "jeans", "shorts")
  int grasp_index;            // index into the garment's grasp-point list
  int grasp_vertex;           // vertex of the rest mesh that is held
  GarmentMaterial material;   // simulation setting
  TriangleMesh hanging_mesh;  // settled state, metres, world frame: held point at the origin, gravity −z
  int settle_steps = 0;       // simulation steps until the state was stationary
  double seconds = 0;         // wall time of the simulation of this entry
  std::string file;           // entry file relative to the database folder (set by add / load)
};

class GarmentDatabase {
 public:
  GarmentDatabase() = default;
  // garment: name; category: class label; rest_mesh: metres; grasp_points: the grasp-point list.
  GarmentDatabase(std::string garment, std::string category, TriangleMesh rest_mesh,
                  std::vector<GraspPoint> grasp_points);

  const std::string& garment() const noexcept { return garment_; }
  const std::string& category() const noexcept { return category_; }
  const TriangleMesh& rest_mesh() const noexcept { return rest_mesh_; }
  const std::vector<GraspPoint>& grasp_points() const noexcept { return grasp_points_; }
  const std::vector<GarmentDatabaseEntry>& entries() const noexcept { return entries_; }
  std::size_t size() const noexcept { return entries_.size(); }

  // The simulation mesh at rest (rest frame) and, per simulation vertex, the nearest rest-mesh vertex. Empty mesh
  // and map when the simulation ran on the rest mesh itself (then hanging_mesh vertex i is rest vertex i).
  const TriangleMesh& sim_rest_mesh() const noexcept { return sim_rest_mesh_; }
  const std::vector<int>& sim_to_rest() const noexcept { return sim_to_rest_; }
  // Throws mrf3d::Error unless map.size() == mesh.num_vertices() and every index is a rest vertex.
  void set_simulation_mesh(TriangleMesh mesh, std::vector<int> map);

  // Index of the entry for (grasp_index, material name), if present.
  std::optional<std::size_t> find(int grasp_index, const std::string& material) const;

  // Appends an entry (in memory). Throws mrf3d::Error if grasp_index / grasp_vertex is out of range, the
  // (grasp, material) pair is already present, or the mesh is empty.
  void add(GarmentDatabaseEntry entry);

  // Writes the whole database to dir (created if missing): index, rest mesh, every entry file.
  void save(const std::filesystem::path& dir) const;
  // Writes one entry's file and then the index (atomic each), for incremental, resumable builds. The entry must
  // have been add()-ed. The rest mesh / sim mesh are written when missing.
  void save_entry(const std::filesystem::path& dir, std::size_t entry) const;

  // Reads a database folder. Throws mrf3d::InputError naming the file for a missing index, another format or
  // version, a malformed index, or a listed entry file that is missing or unreadable (truncated).
  static GarmentDatabase load(const std::filesystem::path& dir);

  static constexpr const char* kFormat = "mrf3d-garment-db";  // format name in garment_db.json
  static constexpr int kVersion = 1;                          // format version in garment_db.json

 private:
  void write_index(const std::filesystem::path& dir) const;
  std::string garment_;                        // garment name
  std::string category_;                       // category label
  TriangleMesh rest_mesh_;                     // rest mesh [m]
  std::vector<GraspPoint> grasp_points_;       // grasp-point list
  TriangleMesh sim_rest_mesh_;                 // coarsened simulation mesh at rest, or empty
  std::vector<int> sim_to_rest_;               // simulation vertex → nearest rest vertex, or empty
  std::vector<GarmentDatabaseEntry> entries_;  // simulated states
};

}  // namespace mrf3d

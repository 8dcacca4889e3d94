#include "mrf3d/garment/garment_database.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace fs = std::filesystem;
using nlohmann::json;

std::vector<GarmentMaterial> default_garment_materials() {
  // Soft knit (sweater-like), medium cotton, stiff denim. Stiffness values are Bullet's kLST in (0, 1].
  return {
      {"soft", 0.6f, 0.05f, 0.3f, 0.20f, 0.05f},
      {"medium", 0.9f, 0.2f, 0.4f, 0.30f, 0.05f},
      {"stiff", 1.0f, 0.6f, 0.5f, 0.45f, 0.05f},
  };
}

namespace {

constexpr const char* kIndexFile = "garment_db.json";
constexpr const char* kRestFile = "rest.ply";
constexpr const char* kSimRestFile = "sim_rest.ply";

bool valid_material_name(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

std::string entry_file_name(int grasp_index, const std::string& material) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "g%04d_", grasp_index);
  return std::string("entries/") + buf + material + ".ply";
}

json material_to_json(const GarmentMaterial& m) {
  return {
      {"name", m.name},         {"stretch_stiffness", m.stretch_stiffness}, {"bending_stiffness", m.bending_stiffness},
      {"friction", m.friction}, {"mass_per_area", m.mass_per_area},         {"damping", m.damping}};
}

GarmentMaterial material_from_json(const json& j) {
  GarmentMaterial m{j.at("name").get<std::string>(), j.at("stretch_stiffness").get<float>(),
                    j.at("bending_stiffness").get<float>(), j.at("friction").get<float>(),
                    j.at("mass_per_area").get<float>()};
  m.damping = j.value("damping", 0.05f);
  return m;
}

}  // namespace

GarmentDatabase::GarmentDatabase(std::string garment, std::string category, TriangleMesh rest_mesh,
                                 std::vector<GraspPoint> grasp_points)
    : garment_(std::move(garment)),
      category_(std::move(category)),
      rest_mesh_(std::move(rest_mesh)),
      grasp_points_(std::move(grasp_points)) {
  for (std::size_t i = 0; i < grasp_points_.size(); ++i)
    if (grasp_points_[i].vertex < 0 || grasp_points_[i].vertex >= rest_mesh_.num_vertices())
      throw Error("garment database: grasp point " + std::to_string(i) + " names vertex " +
                  std::to_string(grasp_points_[i].vertex) + " (rest mesh has " +
                  std::to_string(rest_mesh_.num_vertices()) + " vertices)");
}

void GarmentDatabase::set_simulation_mesh(TriangleMesh mesh, std::vector<int> map) {
  if (static_cast<Eigen::Index>(map.size()) != mesh.num_vertices())
    throw Error("garment database: simulation map has " + std::to_string(map.size()) + " entries for " +
                std::to_string(mesh.num_vertices()) + " simulation vertices");
  for (int v : map)
    if (v < 0 || v >= rest_mesh_.num_vertices())
      throw Error("garment database: simulation map names rest vertex " + std::to_string(v) + " out of range");
  sim_rest_mesh_ = std::move(mesh);
  sim_to_rest_ = std::move(map);
}

std::optional<std::size_t> GarmentDatabase::find(int grasp_index, const std::string& material) const {
  for (std::size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].grasp_index == grasp_index && entries_[i].material.name == material) return i;
  return std::nullopt;
}

void GarmentDatabase::add(GarmentDatabaseEntry entry) {
  if (entry.grasp_index < 0 || entry.grasp_index >= static_cast<int>(grasp_points_.size()))
    throw Error("garment database: grasp index " + std::to_string(entry.grasp_index) + " out of range (" +
                std::to_string(grasp_points_.size()) + " grasp points)");
  if (entry.grasp_vertex < 0 || entry.grasp_vertex >= rest_mesh_.num_vertices())
    throw Error("garment database: grasp vertex " + std::to_string(entry.grasp_vertex) + " out of range");
  if (!valid_material_name(entry.material.name))
    throw Error("garment database: material name '" + entry.material.name + "' (use 1-64 letters, digits, '_' or '-')");
  if (entry.hanging_mesh.empty()) throw Error("garment database: entry has an empty hanging mesh");
  const Eigen::Index expect = sim_rest_mesh_.empty() ? rest_mesh_.num_vertices() : sim_rest_mesh_.num_vertices();
  if (entry.hanging_mesh.num_vertices() != expect)
    throw Error("garment database: hanging mesh has " + std::to_string(entry.hanging_mesh.num_vertices()) +
                " vertices, the simulation mesh " + std::to_string(expect));
  if (find(entry.grasp_index, entry.material.name))
    throw Error("garment database: entry (grasp " + std::to_string(entry.grasp_index) + ", material " +
                entry.material.name + ") already present");
  entry.file = entry_file_name(entry.grasp_index, entry.material.name);
  entries_.push_back(std::move(entry));
}

void GarmentDatabase::write_index(const fs::path& dir) const {
  json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["garment"] = garment_;
  j["category"] = category_;
  j["rest_mesh"] = kRestFile;
  j["rest_vertices"] = rest_mesh_.num_vertices();
  j["frame"] = "hanging meshes: metres, held point at the origin, gravity -z";
  if (!sim_rest_mesh_.empty()) {
    j["sim_rest_mesh"] = kSimRestFile;
    j["sim_to_rest"] = sim_to_rest_;
  }
  json gp = json::array();
  for (const GraspPoint& g : grasp_points_)
    gp.push_back({{"vertex", g.vertex},
                  {"position", {g.position.x(), g.position.y(), g.position.z()}},
                  {"uv", {g.uv.x(), g.uv.y()}},
                  {"chart", g.chart}});
  j["grasp_points"] = gp;
  json es = json::array();
  for (const GarmentDatabaseEntry& e : entries_)
    es.push_back({{"file", e.file},
                  {"garment", e.garment},
                  {"category", e.category},
                  {"grasp_index", e.grasp_index},
                  {"grasp_vertex", e.grasp_vertex},
                  {"material", material_to_json(e.material)},
                  {"settle_steps", e.settle_steps},
                  {"seconds", e.seconds}});
  j["entries"] = es;
  write_file_atomically(dir / kIndexFile, [&](const fs::path& tmp) {
    std::ofstream f(tmp, std::ios::binary);
    f << j.dump(1) << "\n";
    f.close();
    if (!f) throw Error(tmp.string() + ": write failed");
  });
}

void GarmentDatabase::save_entry(const fs::path& dir, std::size_t entry) const {
  if (entry >= entries_.size()) throw Error("garment database: save_entry: no entry " + std::to_string(entry));
  fs::create_directories(dir / "entries");
  if (!fs::exists(dir / kRestFile)) write_triangle_mesh(dir / kRestFile, rest_mesh_);
  if (!sim_rest_mesh_.empty() && !fs::exists(dir / kSimRestFile))
    write_triangle_mesh(dir / kSimRestFile, sim_rest_mesh_);
  write_triangle_mesh(dir / entries_[entry].file, entries_[entry].hanging_mesh);
  write_index(dir);
}

void GarmentDatabase::save(const fs::path& dir) const {
  fs::create_directories(dir / "entries");
  write_triangle_mesh(dir / kRestFile, rest_mesh_);
  if (!sim_rest_mesh_.empty()) write_triangle_mesh(dir / kSimRestFile, sim_rest_mesh_);
  for (const GarmentDatabaseEntry& e : entries_) write_triangle_mesh(dir / e.file, e.hanging_mesh);
  write_index(dir);
}

GarmentDatabase GarmentDatabase::load(const fs::path& dir) {
  const fs::path index = dir / kIndexFile;
  const std::string src = index.string();
  std::ifstream f(index, std::ios::binary);
  if (!f) throw InputError(src, "", "cannot open the garment database index (is " + dir.string() + " a database?)");
  std::stringstream ss;
  ss << f.rdbuf();
  json j;
  try {
    j = json::parse(ss.str());
  } catch (const json::exception& e) {
    throw InputError(src, "", std::string("malformed index (truncated?): ") + e.what());
  }
  if (!j.is_object() || j.value("format", std::string()) != kFormat)
    throw InputError(src, "", std::string("not a garment database (format is not '") + kFormat + "')");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != kVersion)
    throw InputError(src, "",
                     "garment database version " + (j.contains("version") ? j["version"].dump() : std::string("?")) +
                         ", this build reads version " + std::to_string(kVersion));
  GarmentDatabase db;
  try {
    std::vector<GraspPoint> gps;
    for (const json& g : j.at("grasp_points")) {
      GraspPoint p;
      p.vertex = g.at("vertex").get<int>();
      const auto pos = g.at("position").get<std::vector<float>>();
      const auto uv = g.at("uv").get<std::vector<float>>();
      if (pos.size() != 3 || uv.size() != 2) throw InputError(src, "grasp_points", "bad position / uv");
      p.position = Eigen::Vector3f(pos[0], pos[1], pos[2]);
      p.uv = Eigen::Vector2f(uv[0], uv[1]);
      p.chart = g.at("chart").get<int>();
      gps.push_back(p);
    }
    TriangleMesh rest = read_triangle_mesh(dir / j.at("rest_mesh").get<std::string>());
    if (rest.num_vertices() != j.at("rest_vertices").get<Eigen::Index>())
      throw InputError(src, "rest_vertices",
                       "the rest mesh file has " + std::to_string(rest.num_vertices()) + " vertices, the index says " +
                           j.at("rest_vertices").dump());
    db = GarmentDatabase(j.at("garment").get<std::string>(), j.at("category").get<std::string>(), std::move(rest),
                         std::move(gps));
    if (j.contains("sim_rest_mesh"))
      db.set_simulation_mesh(read_triangle_mesh(dir / j["sim_rest_mesh"].get<std::string>()),
                             j.at("sim_to_rest").get<std::vector<int>>());
    std::size_t k = 0;
    for (const json& e : j.at("entries")) {
      GarmentDatabaseEntry entry;
      entry.garment = e.at("garment").get<std::string>();
      entry.category = e.at("category").get<std::string>();
      entry.grasp_index = e.at("grasp_index").get<int>();
      entry.grasp_vertex = e.at("grasp_vertex").get<int>();
      entry.material = material_from_json(e.at("material"));
      entry.settle_steps = e.value("settle_steps", 0);
      entry.seconds = e.value("seconds", 0.0);
      const std::string file = e.at("file").get<std::string>();
      if (file != entry_file_name(entry.grasp_index, entry.material.name))
        throw InputError(src, "entry " + std::to_string(k),
                         "entry file '" + file + "' does not match its grasp/material");
      entry.hanging_mesh = read_triangle_mesh(dir / file);
      try {
        db.add(std::move(entry));
      } catch (const InputError&) {
        throw;
      } catch (const Error& err) {
        throw InputError(src, "entry " + std::to_string(k), err.what());
      }
      ++k;
    }
  } catch (const json::exception& e) {
    throw InputError(src, "", std::string("malformed index: ") + e.what());
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw InputError(src, "", e.what());
  }
  return db;
}

}  // namespace mrf3d

#include "eval_garment_unseen.h"

#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <numeric>

#include "cli_common.h"
#include "garment_cli_common.h"
#include "mrf3d/garment/compute_geodesic_distances.h"
#include "mrf3d/garment/compute_grasp_points.h"
#include "mrf3d/garment/read_garment_mesh.h"
#include "mrf3d/garment/reconstruct_hanging_garment.h"
#include "mrf3d/garment/simplify_garment_mesh.h"
#include "mrf3d/garment/transfer_grasp_point.h"
#include "mrf3d/geometry/kd_tree.h"
#include "mrf3d/io/write_triangle_mesh.h"
#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"
#include "mrf3d/util/progress_bar.h"
#include "mrf3d/util/seconds_since.h"
#include "mrf3d/util/write_line_plot.h"

namespace mrf3d::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// One capture of an unseen garment.
struct UnseenPose {
  int grasp_index = -1;              // index into the unseen garment's grasp points
  int held_rest_vertex = -1;         // held vertex of the unseen rest mesh
  int held_sim_vertex = -1;          // the same on its simulation mesh
  int truth_vertex = -1;             // the held point transferred to the database's rest mesh
  GarmentMaterial material;          // the gap material
  std::string failure;               // the simulation's error, if it did not settle
  TriangleMesh hanging;              // settled state
  GarmentCode code;                  // code of the reconstruction
  std::int64_t entry[2] = {-1, -1};  // nearest database entry, plain / weighted
  double error[2] = {0, 0};          // geodesic error on the database rest mesh [m], plain / weighted
  std::string category[2];           // --other-db: the union's nearest category, plain / weighted
};

}  // namespace

nlohmann::json evaluate_unseen_garments(const UnseenGarmentOptions& options, const UnseenContext& c) {
  const GarmentDatabase& db = *c.db;
  const bool classify = c.union_index != nullptr;
  const GeodesicDistances geodesics(db.rest_mesh());
  nlohmann::json garments = nlohmann::json::array();
  std::string csv =
      "garment,pose,grasp_index,held_vertex,material,truth_vertex,entry_plain,entry_weighted,predicted_plain,"
      "predicted_weighted,error_plain_m,error_weighted_m";
  if (classify) csv += ",category_plain,category_weighted";
  csv += "\n";
  struct Marked {
    std::string name;
    TriangleMesh mesh;
  };
  std::vector<Marked> marked;
  std::vector<PlotSeries> curves;  // geodesic-error CDF per garment and metric

  for (std::size_t g = 0; g < options.meshes.size(); ++g) {
    const std::string& path = options.meshes[g];
    const std::string name = fs::path(path).stem().string();
    GarmentMeshOptions mo;
    mo.scale = options.scale;
    const GarmentMesh garment = naming_input(path, [&] { return read_garment_mesh(path, mo); });
    GraspPointOptions go;
    go.spacing = c.spacing;
    go.seed = c.seed;
    const GraspPointResult grasp = naming_input(path, [&] { return compute_grasp_points(garment, go); });
    const SimplifiedMesh sim = simplify_garment_mesh(garment.mesh, c.max_sim_vertices);
    const KdTree3f sim_tree(sim.mesh.vertices());
    const GraspPointTransfer transfer(garment.mesh, db.rest_mesh());

    // Poses: a seeded choice of the garment's grasp points.
    Rng rng = derive_rng(c.seed, 500000 + g);
    std::vector<int> order(grasp.points.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(std::min<std::size_t>(order.size(), static_cast<std::size_t>(options.poses)));
    std::vector<UnseenPose> poses(order.size());
    for (std::size_t k = 0; k < poses.size(); ++k) {
      UnseenPose& p = poses[k];
      p.grasp_index = order[k];
      const GraspPoint& gp = grasp.points[static_cast<std::size_t>(p.grasp_index)];
      p.held_rest_vertex = gp.vertex;
      p.held_sim_vertex = sim_tree.nearest(gp.position).first;
      p.truth_vertex = transfer.to_vertex(gp.position);
      Rng r = derive_rng(c.seed, 600000 + 1000 * g + k);
      p.material = gap_material(c.db_materials, r, static_cast<int>(k));
    }

    // Simulate (parallel, one Bullet world each); a pose that does not settle is reported and left out.
    {
      ProgressBar bar("simulate " + name, poses.size());
      tbb::parallel_for(std::size_t{0}, poses.size(), std::size_t{1}, [&](std::size_t k) {
        HangingSimulationOptions so = c.simulation;
        so.seed = derive_rng(c.seed, 700000 + 1000 * g + k)();
        try {
          poses[k].hanging = simulate_hanging_garment(sim.mesh, poses[k].held_sim_vertex, poses[k].material, so).mesh;
        } catch (const Error& e) {
          poses[k].failure = e.what();
        }
        bar.advance();
      });
    }
    int failed = 0;
    for (const UnseenPose& p : poses)
      if (!p.failure.empty()) {
        ++failed;
        spdlog::warn("{}: grasp point {} left out: {}", path, p.grasp_index, p.failure);
      }
    if (!poses.empty() && failed == static_cast<int>(poses.size()))
      throw Error(path + ": no pose of the unseen garment settled (first: " + poses.front().failure + ")");

    // Capture, reconstruct, code, recognise.
    std::vector<double> errors[2];
    std::map<std::string, int> category_counts[2];
    {
      ProgressBar bar("reconstruct " + name, poses.size() - static_cast<std::size_t>(failed));
      for (std::size_t k = 0; k < poses.size(); ++k) {
        UnseenPose& p = poses[k];
        if (!p.failure.empty()) continue;
        HangingCaptureOptions r = c.rig;
        r.seed = derive_rng(c.seed, 800000 + 1000 * g + k)();
        const HangingReconstruction rec = reconstruct_hanging_garment(p.hanging, r);
        p.code = compute_volume_feature(*rec.volume, rec.world_to_garment, c.features).code;
        const std::vector<double> dist = geodesics.from(p.truth_vertex);
        for (int m = 0; m < 2; ++m) {
          const HammingMetric metric = m ? HammingMetric::weighted : HammingMetric::plain;
          float d = 0;
          c.index->search(p.code, 1, std::span(&d, 1), std::span(&p.entry[m], 1), metric);
          const int vertex = db.entries()[static_cast<std::size_t>(p.entry[m])].grasp_vertex;
          const double e = dist[static_cast<std::size_t>(vertex)];
          p.error[m] =
              std::isfinite(e)
                  ? e
                  : static_cast<double>(
                        (db.rest_mesh().vertices().row(vertex) - db.rest_mesh().vertices().row(p.truth_vertex)).norm());
          errors[m].push_back(p.error[m]);
          if (classify) {
            std::int64_t label = -1;
            c.union_index->search(p.code, 1, std::span(&d, 1), std::span(&label, 1), metric);
            p.category[m] =
                (*c.category_names)[static_cast<std::size_t>((*c.category_of)[static_cast<std::size_t>(label)])];
            ++category_counts[m][p.category[m]];
          }
        }
        bar.advance();
      }
    }

    // Rows, marked meshes, summary.
    int written = 0;
    for (std::size_t k = 0; k < poses.size(); ++k) {
      const UnseenPose& p = poses[k];
      if (!p.failure.empty()) continue;
      const int pred[2] = {db.entries()[static_cast<std::size_t>(p.entry[0])].grasp_vertex,
                           db.entries()[static_cast<std::size_t>(p.entry[1])].grasp_vertex};
      csv += name + "," + std::to_string(k) + "," + std::to_string(p.grasp_index) + "," +
             std::to_string(p.held_rest_vertex) + "," + p.material.name + "," + std::to_string(p.truth_vertex) + "," +
             std::to_string(p.entry[0]) + "," + std::to_string(p.entry[1]) + "," + std::to_string(pred[0]) + "," +
             std::to_string(pred[1]) + "," + std::to_string(p.error[0]) + "," + std::to_string(p.error[1]);
      if (classify) csv += "," + p.category[0] + "," + p.category[1];
      csv += "\n";
      if (written < options.marked) {
        marked.push_back({name + "_" + std::to_string(k) + "_predicted.ply",
                          marked_rest_mesh(db.rest_mesh(), pred[1], p.truth_vertex)});
        marked.push_back(
            {name + "_" + std::to_string(k) + "_truth.ply", marked_rest_mesh(garment.mesh, -1, p.held_rest_vertex)});
        ++written;
      }
    }
    nlohmann::json row{{"garment", name},
                       {"mesh", path},
                       {"grasp_points", grasp.points.size()},
                       {"poses", poses.size() - static_cast<std::size_t>(failed)},
                       {"failed_simulations", failed},
                       {"mean_error_plain_m", mean_of(errors[0])},
                       {"median_error_plain_m", median_of(errors[0])},
                       {"mean_error_weighted_m", mean_of(errors[1])},
                       {"median_error_weighted_m", median_of(errors[1])}};
    if (classify) {
      const double n = static_cast<double>(errors[0].size());
      nlohmann::json shares[2];
      for (int m = 0; m < 2; ++m)
        for (const auto& [cat, count] : category_counts[m]) shares[m][cat] = count / n;
      row["category_plain"] = shares[0];
      row["category_weighted"] = shares[1];
    }
    garments.push_back(row);
    curves.push_back(error_cdf_series(errors[0], name + ", plain Hamming"));
    curves.push_back(error_cdf_series(errors[1], name + ", weighted"));
  }

  const fs::path dir = c.out / "unseen";
  fs::create_directories(c.out);
  write_directory_atomically(dir, [&](const fs::path& tmp) {
    {
      std::ofstream f(tmp / "unseen.csv");
      f << csv;
      f.close();
      if (!f) throw Error((dir / "unseen.csv").string() + ": write failed");
    }
    for (const Marked& m : marked) write_triangle_mesh(tmp / m.name, m.mesh);
    PlotOptions po;
    po.title = "unseen garments against " + db.garment() + ": geodesic error of the grasp point";
    po.x_label = "geodesic error on the " + db.garment() + " rest mesh [cm]";
    po.y_label = "fraction of captures";
    po.y_min = 0;
    po.y_max = 1;
    write_line_plot(tmp / "error_cdf.png", curves, po);
  });
  return {{"database_garment", db.garment()},
          {"correspondence", "per-axis bounding-box transfer about the area centroids (GraspPointTransfer)"},
          {"folder", dir.string()},
          {"garments", garments}};
}

}  // namespace mrf3d::cli

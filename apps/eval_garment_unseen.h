#pragma once
// eval garment --unseen: recognising garments that the database does not hold (seed §4.5.4, Fig. 4.13). Each unseen
// garment (e.g. the DiffAvatar t-shirt against the sweater's database) gets its own grasp points; some of them,
// seeded, are simulated hanging with a gap material, captured with the rig (Kinect noise, ICP rotation
// compensation), coded, and recognised with the plain and the weighted Hamming distance — the weights learned on the
// database garment's own calibration captures, as in the seed. The true grasp point is carried to the database
// garment's rest mesh by GraspPointTransfer (a crude per-axis correspondence, see its header) and the prediction is
// scored by the geodesic distance there; with --other-db the nearest entry of the union also gives a category.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "mrf3d/garment/compute_garment_feature.h"
#include "mrf3d/garment/garment_database.h"
#include "mrf3d/garment/hamming_index.h"
#include "mrf3d/garment/hanging_capture.h"
#include "mrf3d/garment/simulate_hanging_garment.h"

namespace mrf3d::cli {

struct UnseenGarmentOptions {
  std::vector<std::string> meshes;  // unseen garment meshes
  double scale = 1.0;               // their units to metres
  int poses = 10;                   // grasp points captured per garment (a seeded choice of its quarter's points)
  int marked = 3;                   // per garment, marked rest meshes written for the first this many poses
};

// What the unseen-garment evaluation takes from the main one.
struct UnseenContext {
  const GarmentDatabase* db = nullptr;                       // the database recognised against
  const HammingIndex* index = nullptr;                       // its codes, the learned weights set
  const HammingIndex* union_index = nullptr;                 // --other-db: the union index (weights set), or null
  const std::vector<std::int64_t>* category_of = nullptr;    // union id → index into category_names
  const std::vector<std::string>* category_names = nullptr;  // categories of the union
  std::vector<GarmentMaterial> db_materials;                 // the gap materials are drawn between these
  HangingCaptureOptions rig;                                 // capture and fusion
  GarmentFeatureOptions features;                            // the code
  HangingSimulationOptions simulation;                       // stopping rule (the seed is set per pose)
  int max_sim_vertices = 3000;                               // coarsening of the unseen mesh for simulation
  double spacing = 0.05;                                     // grasp-point spacing [m]
  std::uint64_t seed = 0;                                    // every random choice
  std::filesystem::path out;                                 // unseen/ (per-pose CSV and marked meshes) goes here
};

// Runs the evaluation and writes out/unseen/ (atomically: unseen.csv, error_cdf.png, <garment>_<k>_predicted.ply with
// the database rest mesh marked (red: predicted, weighted; yellow: the transferred truth), <garment>_<k>_truth.ply with
// the unseen rest mesh and its held point). Returns the JSON summary (per garment: mean / median geodesic error,
// plain and weighted, category shares, failed simulations). Throws InputError naming a mesh that cannot be read or
// prepared, and Error when no pose of a garment settles.
nlohmann::json evaluate_unseen_garments(const UnseenGarmentOptions& options, const UnseenContext& context);

}  // namespace mrf3d::cli

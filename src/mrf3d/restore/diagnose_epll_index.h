#pragma once
// Diagnostics of the EPLL component index (seed §5.5.2, Figs. 5.5 and 5.6): how often the index picks the same
// dominant Gaussian as the brute-force search of eq. 5.9, per tree depth and per training-set size, with the unary
// term alone (leaf top-1) and with the Potts pairwise term (cost-volume filtering); and the top-m coverage of the
// shortlist (how often k* is among the index's m best components, EpllComponentIndex::search with top = m).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "mrf3d/restore/epll_component_index.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

struct EpllIndexDiagnosis {
  double sigma = 25.0 / 255;                   // noise level of training and test runs ([0, 1] scale)
  std::vector<int> depths{8, 10, 12, 14, 16};  // tree depths (trained on patches_per_tree patches per β)
  std::vector<std::size_t> training_sizes;     // extra rows: patches per β at training.tree.max_depth (Fig. 5.6)
  std::size_t patches_per_tree = 50000;        // patches per β of the depth rows
  std::vector<int> shortlist_sizes{2, 4, 8};   // m of the top-m coverage columns (each in [1, K])
  EpllIndexTraining training;                  // tree / proposer options (max_depth replaced per row)
  EpllIndexSearch search;                      // pairwise options (pairwise flag ignored: both are measured)
  EpllOptions epll;                            // β schedule of the exact runs
  std::uint64_t seed = 0;                      // noise, subsets, trees
};

struct EpllIndexDiagnosisRow {
  int depth = 0;                          // tree depth
  std::size_t training_patches = 0;       // training patches per β
  double accuracy_unary = 0;              // fraction of test patches (all stages) where leaf top-1 = exact k*
  double accuracy_pairwise = 0;           // same with the Potts term
  std::vector<double> coverage_unary;     // per shortlist size m: fraction where exact k* is among the leaf's top m
  std::vector<double> coverage_pairwise;  // same among the m best labels of the filtered cost volume (= how often
                                          // indexed-shortlist with that m picks k*)
};

struct EpllIndexDiagnosisTable {
  std::vector<EpllIndexDiagnosisRow> rows;  // depth rows first, then the training-size rows
  std::int64_t test_patches = 0;            // patches scored per row (all test images and stages)
};

// Inputs: prior; clean training and test images (grey, [0, 1]); options.
// Collects training sets (collect_epll_index_training_sets at sigma), records every z-step of exact EPLL on the
// noisy test images (whole patch grids and exact labels), then trains one index per row and scores it.
// Throws mrf3d::Error on no images / no rows, a shortlist size outside [1, K], or as the functions it calls.
EpllIndexDiagnosisTable diagnose_epll_index(const GaussianMixture& gmm, const std::vector<Eigen::MatrixXf>& train,
                                            const std::vector<Eigen::MatrixXf>& test,
                                            const EpllIndexDiagnosis& options);

}  // namespace mrf3d

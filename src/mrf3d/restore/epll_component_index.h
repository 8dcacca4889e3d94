#pragma once
// EpllComponentIndex: the seed's index of a GMM patch prior (ch. 5, §5.3–5.4) — one LinearSplitTree per β of the
// half-quadratic schedule, trained by seed Algorithm 4 (GmmSplitProposer) to predict the dominant Gaussian k* of
// eq. 5.9 from a DC-removed patch. FAISS-style interface: train / search / reset / save / load over flat arrays.
//
// Training data (seed §5.4.2): exact EPLL (epll_denoise) runs on noisy training images; at every z-step the
// EpllOptions::on_z_step hook sees the z-step input x (the previous x-step output) and the exact k* of every patch;
// a fixed quota of random patches (DC removed) with their k* is kept per β, up to patches_per_tree per β.
//
// Search (seed §5.3): the tree of the nearest β (log scale) routes every patch to a leaf holding φ, the
// distribution of k* among its training patches. Unary term −φ (eq. 5.13); with the pairwise Potts term
// 1 − |I_i − I_j| on neighbouring patches (eq. 5.14, I = patch means) the labels come from guided-filter
// cost-volume filtering over the patch grid with the means as guide (filter_sparse_cost_volume.h, the sparse form
// of eq. 5.15's inference), winner-take-all; without it, the top class of each leaf.
//
// File: util/binary_file.h container "mrf3d-epll-index", version 1 (CRC-32 checked). Payload: u32 K, u32 d,
// u64 prior fingerprint, u32 tree count, then per tree an f64 β and the LinearSplitTree payload. Loading checks K,
// d and the fingerprint against the prior it is meant for.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include "mrf3d/core/linear_split_tree.h"
#include "mrf3d/restore/epll_denoise.h"
#include "mrf3d/restore/gaussian_mixture.h"
#include "mrf3d/restore/gmm_split_proposer.h"

namespace mrf3d {

// One β's training set.
struct EpllIndexTrainingSet {
  double beta = 0;                   // β of the z-steps the patches come from
  RowMatrixXf patches;               // n × d DC-removed z-step inputs
  std::vector<std::int32_t> labels;  // exact k* of each patch (eq. 5.9)
};

// Options of collect_epll_index_training_sets.
struct EpllIndexCollection {
  std::vector<double> sigmas{15.0 / 255, 25.0 / 255, 50.0 / 255};  // noise levels (on the [0, 1] scale)
  std::size_t patches_per_tree = 200000;                           // patches kept per β (at most)
  EpllOptions epll;                                                // schedule / λ of the exact runs
  std::uint64_t seed = 0;                                          // noise and subsampling
  std::function<void()> on_run;                                    // after each exact EPLL run (progress)
};

// Runs exact EPLL on every clean image corrupted by every σ (noise from derive_rng(seed, run)), collecting the
// z-step inputs and exact labels; β values equal to 1e-6 relative are merged. Returns one set per distinct β,
// ascending. Throws mrf3d::Error on no images, σ ≤ 0 or patches_per_tree = 0.
std::vector<EpllIndexTrainingSet> collect_epll_index_training_sets(const std::vector<Eigen::MatrixXf>& clean_images,
                                                                   const GaussianMixture& gmm,
                                                                   const EpllIndexCollection& options);

// Options of EpllComponentIndex::train.
struct EpllIndexTraining {
  LinearSplitTreeOptions tree = [] {
    LinearSplitTreeOptions o;
    o.max_depth = 12;
    o.gamma = 0.5f;
    o.min_samples_leaf = 5;
    o.optimize_threshold = true;  // exact offset sweep: +1-2 points of accuracy at K = 200 (eval restore --diagnose)
    return o;
  }();                               // depth 12, γ = 0.5 (seed), exact thresholds
  GmmSplitProposerOptions proposer;  // Algorithm 4 sampling
  std::uint64_t seed = 0;            // tree seeds
  std::function<void()> on_tree;     // after each tree (progress)
};

// Options of EpllComponentIndex::search.
struct EpllIndexSearch {
  bool pairwise = true;   // Potts term by cost-volume filtering (false: unary only, leaf top-1)
  int radius = 1;         // guided-filter radius on the patch grid (1: +0.3 dB over 2 at K = 200, sigma 25)
  float epsilon = 1e-2f;  // guided-filter ε (squared intensity units)
  int leaf_classes = 2;   // most probable classes of each leaf entered in the cost volume (2: the shortlist's PSNR
                          // of 4 within ±0.02 dB on Set12 crops at 12 % less CPU; m = 1 loses 0.03 dB)
  int tile = 32;          // tile side of the sparse cost-volume filter
  int tile_labels = 0;    // labels filtered per tile, the most frequent (0 = all: exact sparse filtering)
};

class EpllComponentIndex {
 public:
  // Trains one tree per training set with GmmSplitProposer(gmm, β). Replaces any previous content and binds the
  // index to gmm. Throws mrf3d::Error on no sets, a set whose dimension differs from the prior, or labels ≥ K.
  void train(const GaussianMixture& gmm, const std::vector<EpllIndexTrainingSet>& sets,
             const EpllIndexTraining& options);

  // Chooses a component per patch.
  // Inputs: patches N×d (DC removed, patch order of epll_steps.h for an (H−p+1)×(W−p+1) grid, ny = H−p+1 rows),
  //         their means, ny, β of the stage, options.
  // Output: components (N values in [0, K)).
  // Throws mrf3d::Error on an empty index or a size mismatch.
  void search(const RowMatrixXf& patches, const Eigen::VectorXf& means, int ny, double beta,
              const EpllIndexSearch& options, std::vector<std::int32_t>& components) const;

  // The m best components per patch (the shortlist of indexed EPLL, rescored by rescore_epll_shortlist.h).
  // With the pairwise term: the m best labels of the filtered cost volume (filter_sparse_cost_volume_top; labels
  // listed nowhere near a patch count at cost 0). Unary only: the leaf's m most probable classes, then, where a
  // leaf holds fewer, the lowest other component ids (cost 0). Either way m = K lists every component once (with
  // tile_labels = 0) and m = 1 gives search()'s components.
  // Inputs: as search, plus top = m in [1, K]. Output: candidates, N·m values patch-major (patch i owns
  // [i·m, i·m + m)), best first; −1 only where tile_labels > 0 leaves a patch fewer than m candidates.
  // Throws as search, and on m outside [1, K].
  // costs (optional): each candidate's filtered cost (pairwise) or −φ (unary), ≤ 0 for the labels listed near a
  // patch, 0 for the fillers.
  void search(const RowMatrixXf& patches, const Eigen::VectorXf& means, int ny, double beta,
              const EpllIndexSearch& options, int top, std::vector<std::int32_t>& candidates,
              std::vector<float>* costs = nullptr) const;

  // The tree used for β: nearest tree β on a log scale. Throws on an empty index.
  int nearest_tree(double beta) const;

  void reset();  // empties the index
  bool empty() const noexcept { return trees_.empty(); }
  int size() const noexcept { return static_cast<int>(trees_.size()); }  // number of trees
  const std::vector<double>& betas() const noexcept { return betas_; }   // β of each tree, ascending
  const LinearSplitTree& tree(int i) const { return trees_.at(static_cast<std::size_t>(i)); }
  int components() const noexcept { return components_; }  // K of the prior
  int dim() const noexcept { return dim_; }                // d of the prior
  std::uint64_t fingerprint() const noexcept { return fingerprint_; }

  // save: throws mrf3d::Error on an empty index or a failed write (atomic). load: InputError naming the file on a
  // missing / truncated / corrupted / other-version file, or one built for another prior (K, d or fingerprint).
  void save(const std::filesystem::path& path) const;
  static EpllComponentIndex load(const std::filesystem::path& path, const GaussianMixture& prior);

 private:
  std::vector<double> betas_;           // β per tree, ascending
  std::vector<LinearSplitTree> trees_;  // one per β
  int components_ = 0;                  // K
  int dim_ = 0;                         // d
  std::uint64_t fingerprint_ = 0;       // fingerprint_gaussian_mixture of the prior
};

// 64-bit FNV-1a hash of a prior's dimension, weights and covariances (the bytes written by write_gaussian_mixture).
std::uint64_t fingerprint_gaussian_mixture(const GaussianMixture& gmm);

// Default index file of a prior: the prior's path with its extension replaced by ".epll-index".
std::filesystem::path default_epll_index_path(const std::filesystem::path& prior);

}  // namespace mrf3d

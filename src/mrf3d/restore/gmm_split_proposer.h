#pragma once
// The split proposer of seed Algorithm 4 (§5.4.2) for indexing a zero-mean GMM patch prior with a LinearSplitTree:
// candidate hyperplanes from the principal directions of the mixture's Gaussians instead of random directions.
//
// For the stage with β the Gaussians the z-step compares are N(0, Σ_k + I/β) (eq. 5.9): same eigenvectors e_ki as
// Σ_k, eigenvalues λ_ki + 1/β. One candidate pair:
//   1. two distinct components k₁, k₂ sampled by weight — the seed samples by π_k; here, by default, by their
//      frequency among the node's samples (the node's label histogram), which is the seed's rule restricted to the
//      classes the split must actually separate (a component absent from the node cannot help it);
//   2. in each, one of its `top_eigenvectors` strongest eigenvectors e_i, sampled ∝ (λ_i + 1/β)^eigenvalue_power
//      (power 1 = Algorithm 4 line 6; 2 = the "energy" of seed Fig. 5.3);
//   3. w = λ₁e₁ − λ₂e₂ (eq. 5.23) and w = λ₁e₁ + λ₂e₂ (the sign variants: −e is also a principal direction; of the
//      four, w and −w give the same partition with b negated, which the tree's objective scores identically, so
//      two directions cover all four);
//   4. per direction `thresholds_per_direction` offsets: b = 0 (all Gaussians are centred at the origin) and then
//      b ~ N(0, 1) · threshold_scale · spread, where spread is the standard deviation of the node's projections on
//      the unit direction (spread_thresholds, the default) or 1 in the tree's units (the seed's literal N(0, 1)
//      with threshold_scale = 1; on [0, 1] patches it puts nearly every sample on one side, see the report).
// The tree normalises w; b is returned already in the units of the unit normal.
#include <vector>

#include "mrf3d/core/split_proposer.h"
#include "mrf3d/restore/gaussian_mixture.h"

namespace mrf3d {

struct GmmSplitProposerOptions {
  int pairs = 48;                    // component pairs sampled per node (I_max of Algorithm 4), ≥ 1
  int top_eigenvectors = 4;          // principal directions considered per component (strongest first), ≥ 1
  double eigenvalue_power = 1.0;     // p(i | k) ∝ (λ_ki + 1/β)^power over those directions
  int thresholds_per_direction = 3;  // offsets per direction (the first is b = 0), ≥ 1
  bool node_weighted = true;         // sample components by node frequency (true) or by π_k (false, the seed)
  bool spread_thresholds = true;     // b ~ N(0, 1)·scale·spread of the node's projections (true) or N(0, 1) (false)
  double threshold_scale = 0.5;      // scale of the random offsets in spread units
};

class GmmSplitProposer final : public SplitProposer {
 public:
  // Inputs: the prior (zero-mean GMM), the stage's β > 0, options.
  // Throws mrf3d::Error on β ≤ 0, an empty prior or invalid options.
  GmmSplitProposer(const GaussianMixture& gmm, double beta, GmmSplitProposerOptions options = {});

  void propose(const NodeSamples& samples, Rng& rng, std::vector<SplitCandidate>& out) const override;

 private:
  GmmSplitProposerOptions options_;        // as given
  std::vector<double> weights_;            // π_k
  std::vector<Eigen::MatrixXf> axes_;      // per k: d × top principal directions, strongest first
  std::vector<Eigen::VectorXd> shifted_;   // per k: λ + 1/β of those directions
  std::vector<std::vector<double>> pick_;  // per k: sampling weights of those directions
};

}  // namespace mrf3d

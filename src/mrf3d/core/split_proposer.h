#pragma once
// Split proposals for LinearSplitTree: at each node a SplitProposer suggests candidate hyperplanes (w, b); the
// tree keeps the one with the best objective (information gain minus an optional balance term, seed eq. 5.24).
// Proposers are application plug-ins (e.g. the GMM principal-direction proposer of seed Algorithm 4 lives with
// image restoration); this header holds the interface and a generic random oblique proposer.
#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "mrf3d/util/random.h"

namespace mrf3d {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;  // n × d, rows contiguous

// One candidate hyperplane. A sample x goes to the right (positive) child when wᵀx + b ≥ 0, else to the left.
struct SplitCandidate {
  Eigen::VectorXf w;  // direction, d floats; any non-zero length (the tree divides w and b by ‖w‖)
  float b = 0.0f;     // offset
};

// What a proposer sees of a node: the samples the candidates will be evaluated on, gathered contiguous.
// (With LinearSplitTreeOptions::max_eval_samples this is a random subset of the node's samples.)
struct NodeSamples {
  const RowMatrixXf& x;                     // samples, one per row (m × d)
  std::span<const std::int32_t> labels;     // class of each row of x (m values in [0, num_classes))
  std::span<const std::int32_t> histogram;  // rows of x per class (num_classes counts)
  int depth;                                // depth of the node (root 0)
};

// The plug-in interface. propose() is const and must be thread-safe: nodes and trees train in parallel, and all
// randomness must come from `rng` (a per-node stream) so trees are reproducible.
class SplitProposer {
 public:
  virtual ~SplitProposer() = default;

  // Appends candidates for one node to `out` (which arrives empty). Appending none makes the node a leaf.
  // Inputs:
  //   samples  the node's samples (see NodeSamples)
  //   rng      the node's random stream
  // Output:
  //   out      candidates; each w must have samples.x.cols() finite entries, not all zero. Consecutive candidates
  //            with an identical w share one projection (cheap extra thresholds for the same direction).
  virtual void propose(const NodeSamples& samples, Rng& rng, std::vector<SplitCandidate>& out) const = 0;
};

struct RandomObliqueSplitOptions {
  int num_directions = 32;             // random directions per node (>= 0)
  int thresholds_per_direction = 4;    // offsets tried per direction
  int nonzeros = 0;                    // 0: dense N(0,1) directions; k > 0: k distinct random coordinates, N(0,1) each
  int mean_difference_directions = 0;  // extra data-driven directions per node: the difference between the means
                                       // of two classes present in the node (picked by frequency)
};

// Generic proposer: random directions w (dense Gaussian, or sparse with `nonzeros` non-zero entries), and for
// each direction offsets b = −t with the threshold t drawn uniformly between the projections wᵀx_i, wᵀx_j of two
// random samples of the node. Optionally also `mean_difference_directions` directions w = mean_a − mean_b between
// the node means of two random classes a ≠ b (a cheap linear-discriminant guess), whose first threshold is the
// midpoint of the two means' projections. Random Gaussian directions alone approximate an oblique boundary
// poorly in more than a few dimensions; mean differences (or LinearSplitTreeOptions::optimize_threshold) help.
class RandomObliqueSplitProposer final : public SplitProposer {
 public:
  // Throws mrf3d::Error on a negative count, no directions at all, or thresholds_per_direction < 1.
  explicit RandomObliqueSplitProposer(RandomObliqueSplitOptions options = {});

  void propose(const NodeSamples& samples, Rng& rng, std::vector<SplitCandidate>& out) const override;

  const RandomObliqueSplitOptions& options() const noexcept { return options_; }

 private:
  RandomObliqueSplitOptions options_;  // as given
};

}  // namespace mrf3d

#pragma once
// The capture-level decision of the Li et al. 2014 baseline: every frame is classified on its own, the capture's
// label is the majority vote over its frames.
#include <cstdint>
#include <span>

namespace mrf3d {

struct FrameVote {
  std::int64_t label = -1;  // the winning label, −1 when no frame voted
  int votes = 0;            // frames that voted for it
  int voters = 0;           // frames that voted at all (label ≥ 0)
  double distance = 0;      // the winner's summed distance over its voters
};

// Inputs: labels[f] and distances[f] of each frame's nearest neighbour (label < 0: the frame does not vote, e.g.
// no garment seen). Output: the label with the most votes; ties go to the smallest summed distance, then to the
// smallest label. Throws mrf3d::Error if the spans differ in size.
FrameVote vote_frame_labels(std::span<const std::int64_t> labels, std::span<const float> distances);

}  // namespace mrf3d

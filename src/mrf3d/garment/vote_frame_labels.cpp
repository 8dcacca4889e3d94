#include "mrf3d/garment/vote_frame_labels.h"

#include <map>
#include <string>
#include <utility>

#include "mrf3d/util/error.h"

namespace mrf3d {

FrameVote vote_frame_labels(std::span<const std::int64_t> labels, std::span<const float> distances) {
  if (labels.size() != distances.size())
    throw Error("frame vote: " + std::to_string(labels.size()) + " labels but " + std::to_string(distances.size()) +
                " distances");
  std::map<std::int64_t, std::pair<int, double>> tally;  // label → (votes, summed distance); ordered: ties by label
  FrameVote best;
  for (std::size_t f = 0; f < labels.size(); ++f) {
    if (labels[f] < 0) continue;
    auto& t = tally[labels[f]];
    ++t.first;
    t.second += static_cast<double>(distances[f]);
    ++best.voters;
  }
  for (const auto& [label, t] : tally)
    if (best.label < 0 || t.first > best.votes || (t.first == best.votes && t.second < best.distance)) {
      best.label = label;
      best.votes = t.first;
      best.distance = t.second;
    }
  return best;
}

}  // namespace mrf3d

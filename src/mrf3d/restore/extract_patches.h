#pragma once
// Random square patches from grey images (restore/grey_image.h scale), for training the patch prior.
#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "mrf3d/util/random.h"

namespace mrf3d {

// Options of extract_patches.
struct PatchExtraction {
  int patch_size = 8;     // p: patches are p×p
  std::size_t count = 0;  // number of patches to draw
  bool remove_dc = true;  // subtract each patch's own mean (the Zoran–Weiss "no DC" patches)
};

// Draws `count` patches uniformly (with replacement) over all positions where a whole p×p patch fits in any of the
// images — each position of each image equally likely — and returns them as columns, each patch flattened
// column-major (index dx·p + dy, as MATLAB's im2col).
//
// Inputs:
//   images   grey images, rows = y; those smaller than p×p are skipped
//   options  see PatchExtraction
//   rng      the only source of randomness (sequential draws: same seed, same patches)
// Output: (p²)×count float matrix.
// Throws mrf3d::Error if p < 1 or no image holds a whole patch (and count > 0).
Eigen::MatrixXf extract_patches(const std::vector<Eigen::MatrixXf>& images, const PatchExtraction& options, Rng& rng);

}  // namespace mrf3d

#pragma once
// Grey-level images for the restoration module: an Eigen::MatrixXf with rows = image rows (y) and cols = image
// columns (x), values in [0, 1] (8-bit value / 255). Every restore/ algorithm works on this scale; the CLI converts
// noise levels given on the 0–255 scale by dividing by 255.
#include <Eigen/Core>

#include "mrf3d/geometry/image.h"

namespace mrf3d {

// Converts one channel of an 8-bit image to grey in [0, 1].
//
// Inputs:
//   image    W×H×C 8-bit image (ColorImage from read_color_image is RGB)
//   channel  0 ≤ channel < C to copy that channel; -1 for luma 0.299 R + 0.587 G + 0.114 B (ITU-R BT.601, as
//            MATLAB rgb2gray; for a 1-channel image, the channel itself)
// Output: H×W matrix, value / 255.
// Throws mrf3d::Error if channel is out of range.
Eigen::MatrixXf to_grey_image(const ColorImage& image, int channel = -1);

// Converts grey values in [0, 1] back to 8 bits: round(255 v), clamped to 0–255; NaN becomes 0.
//
// Inputs:
//   grey     H×W matrix
//   channels number of identical channels of the result (3 for write_color_image)
Image<std::uint8_t> from_grey_image(const Eigen::MatrixXf& grey, int channels = 3);

}  // namespace mrf3d

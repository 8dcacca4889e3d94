#include "mrf3d/restore/grey_image.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "mrf3d/util/error.h"

namespace mrf3d {

Eigen::MatrixXf to_grey_image(const ColorImage& image, int channel) {
  const int w = image.width(), h = image.height(), c = image.channels();
  if (channel < -1 || channel >= c)
    throw Error("to_grey_image: channel " + std::to_string(channel) + " out of range (image has " + std::to_string(c) +
                " channels)");
  Eigen::MatrixXf grey(h, w);
  const bool luma = channel < 0 && c >= 3;
  const int pick = channel < 0 ? 0 : channel;
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = image.row(y);
    for (int x = 0; x < w; ++x) {
      const std::uint8_t* p = row + static_cast<std::size_t>(x) * c;
      // Luma weights sum to 1, so an exactly grey pixel maps to value / 255 up to float rounding.
      grey(y, x) = luma ? (0.299f * p[0] + 0.587f * p[1] + 0.114f * p[2]) / 255.0f : p[pick] / 255.0f;
    }
  }
  return grey;
}

Image<std::uint8_t> from_grey_image(const Eigen::MatrixXf& grey, int channels) {
  const int h = static_cast<int>(grey.rows()), w = static_cast<int>(grey.cols());
  Image<std::uint8_t> out(w, h, channels);
  for (int y = 0; y < h; ++y) {
    std::uint8_t* row = out.row(y);
    for (int x = 0; x < w; ++x) {
      const float v = grey(y, x);
      const float q = std::isnan(v) ? 0.0f : std::clamp(std::round(v * 255.0f), 0.0f, 255.0f);
      for (int c = 0; c < channels; ++c) row[static_cast<std::size_t>(x) * channels + c] = static_cast<std::uint8_t>(q);
    }
  }
  return out;
}

}  // namespace mrf3d

#pragma once
// Image writers (PNG). Depth: 16-bit grey, round(metres * depth_scale), 0 for invalid; throws mrf3d::Error if a
// depth exceeds the 16-bit range at that scale. Colour: 8-bit RGB. Files appear atomically.
#include <filesystem>

#include "mrf3d/geometry/image.h"

namespace mrf3d {

void write_depth_image(const std::filesystem::path& path, const DepthImage& depth, double depth_scale = 1000.0);
void write_color_image(const std::filesystem::path& path, const ColorImage& color);

}  // namespace mrf3d

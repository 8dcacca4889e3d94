#pragma once
// Image readers. Depth: 16-bit single-channel PNG (or 16-bit PGM, big endian as in NYU), value / depth_scale =
// metres, 0 = no measurement. Colour: PNG (8 or 16 bit, grey/RGB/RGBA), JPEG, PPM/PGM; returned as 3-channel RGB.
// Throw mrf3d::InputError naming the file and the problem.
#include <filesystem>
#include <string>
#include <string_view>

#include "mrf3d/geometry/image.h"

namespace mrf3d {

DepthImage read_depth_image(const std::filesystem::path& path, double depth_scale = 1000.0);
ColorImage read_color_image(const std::filesystem::path& path);

// In-memory variants for fuzzing; format is "png", "jpg" or "pgm"/"ppm".
DepthImage parse_depth_image(std::string_view bytes, std::string_view format, const std::string& source,
                             double depth_scale = 1000.0);

}  // namespace mrf3d

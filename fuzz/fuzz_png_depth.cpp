// libFuzzer target: parse_depth_image (PNG, then PGM) over arbitrary bytes must return or throw mrf3d::Error, never
// crash.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "mrf3d/io/read_image.h"
#include "mrf3d/util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    mrf3d::parse_depth_image(bytes, "png", "fuzz.png");
  } catch (const mrf3d::Error&) {
  }
  try {
    mrf3d::parse_depth_image(bytes, "pgm", "fuzz.pgm");
  } catch (const mrf3d::Error&) {
  }
  return 0;
}

// libFuzzer target: parse_triangle_mesh (OBJ) over arbitrary bytes must return or throw mrf3d::Error, never crash.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "mrf3d/io/read_triangle_mesh.h"
#include "mrf3d/util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    mrf3d::parse_triangle_mesh(bytes, "obj", "fuzz.obj");
  } catch (const mrf3d::Error&) {
  }
  return 0;
}

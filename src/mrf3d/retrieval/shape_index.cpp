#include "mrf3d/retrieval/shape_index.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>

#include "mrf3d/retrieval/multiview_depth_index.h"
#include "mrf3d/retrieval/shape_google_index.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

std::unique_ptr<ShapeIndex> make_shape_index(std::string_view method) {
  if (method == "shape-google") return std::make_unique<ShapeGoogleIndex>();
  if (method == "multiview-depth") return std::make_unique<MultiviewDepthIndex>();
  throw UsageError("unknown retrieval baseline '" + std::string(method) + "' (known: shape-google, multiview-depth)");
}

std::unique_ptr<ShapeIndex> read_shape_index(const std::filesystem::path& path) {
  // Peek at the container's format name (bytes 12…), then let the method's loader check everything.
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot open file");
  char header[12 + 255] = {};
  in.read(header, sizeof header);
  const std::streamsize got = in.gcount();
  std::uint32_t length = 0;
  if (got >= 12) std::memcpy(&length, header + 8, 4);
  const std::string format = got >= 12 && length <= 255 && got >= 12 + static_cast<std::streamsize>(length)
                                 ? std::string(header + 12, length)
                                 : std::string();
  if (format == ShapeGoogleIndex::kFormat) return ShapeGoogleIndex::load(path);
  if (format == MultiviewDepthIndex::kFormat) return MultiviewDepthIndex::load(path);
  throw InputError(path.string(), "",
                   format.empty() ? "not an mrf3d shape index (truncated or not an mrf3d binary file)"
                                  : "not a shape index (format '" + format + "')");
}

}  // namespace mrf3d

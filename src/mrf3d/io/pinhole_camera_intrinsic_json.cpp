#include "mrf3d/io/pinhole_camera_intrinsic_json.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "mrf3d/io/detail/scan_text.h"
#include "mrf3d/util/error.h"

namespace mrf3d {
namespace {
// nlohmann's message without its "[json.exception.xxx] " prefix.
std::string json_message(const nlohmann::json::exception& e) {
  const std::string msg = e.what();
  const std::size_t b = msg.find("] ");
  return b == std::string::npos ? msg : msg.substr(b + 2);
}
}  // namespace

PinholeCameraIntrinsic parse_pinhole_camera_intrinsic(std::string_view text, const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte counts from 1; positions elsewhere are 0-based offsets. e.what() reads
    // "[json.exception.parse_error.101] parse error at line 1, column 2: ..."; keep the tail.
    throw InputError(source, io_detail::byte_pos(e.byte > 0 ? e.byte - 1 : 0), "invalid JSON: " + json_message(e));
  } catch (const nlohmann::json::exception& e) {  // e.g. out_of_range: a number too large for a double
    throw InputError(source, "", "invalid JSON: " + json_message(e));
  }
  if (!j.is_object()) throw InputError(source, "", "expected a JSON object");
  auto integer = [&](const char* key) {
    const auto it = j.find(key);
    if (it == j.end()) throw InputError(source, std::string("key \"") + key + "\"", "missing");
    if (!it->is_number_integer()) throw InputError(source, std::string("key \"") + key + "\"", "must be an integer");
    const auto v = it->get<std::int64_t>();
    if (v <= 0 || v > (1 << 20)) throw InputError(source, std::string("key \"") + key + "\"", "must be in 1..1048576");
    return static_cast<int>(v);
  };
  const int width = integer("width"), height = integer("height");
  const auto it = j.find("intrinsic_matrix");
  const std::string pos = "key \"intrinsic_matrix\"";
  if (it == j.end()) throw InputError(source, pos, "missing");
  if (!it->is_array() || it->size() != 9)
    throw InputError(source, pos, "must be an array of 9 numbers (column-major 3x3)");
  double k[9];
  for (int i = 0; i < 9; ++i) {
    const auto& v = (*it)[static_cast<std::size_t>(i)];
    if (!v.is_number()) throw InputError(source, pos, "entry " + std::to_string(i) + " is not a number");
    k[i] = v.get<double>();
    if (!std::isfinite(k[i])) throw InputError(source, pos, "entry " + std::to_string(i) + " is not finite");
  }
  // Column-major: [fx, 0, 0, skew, fy, 0, cx, cy, 1].
  if (k[1] != 0 || k[2] != 0 || k[5] != 0 || k[8] != 1)
    throw InputError(source, pos, "is not a pinhole matrix (expected [fx,0,0,0,fy,0,cx,cy,1])");
  if (k[3] != 0) throw InputError(source, pos, "has a non-zero skew, which is not supported");
  try {
    return PinholeCameraIntrinsic(width, height, k[0], k[4], k[6], k[7]);
  } catch (const Error& e) {
    throw InputError(source, pos, e.what());
  }
}

PinholeCameraIntrinsic read_pinhole_camera_intrinsic(const std::filesystem::path& path) {
  return parse_pinhole_camera_intrinsic(io_detail::read_file_bytes(path), path.string());
}

void write_pinhole_camera_intrinsic(const std::filesystem::path& path, const PinholeCameraIntrinsic& k) {
  nlohmann::ordered_json j;
  j["width"] = k.width();
  j["height"] = k.height();
  j["intrinsic_matrix"] = {k.fx(), 0.0, 0.0, 0.0, k.fy(), 0.0, k.cx(), k.cy(), 1.0};
  io_detail::write_file_bytes(path, j.dump(4) + "\n");
}

}  // namespace mrf3d

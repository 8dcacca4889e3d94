#include "cli_parse.h"

#include <charconv>
#include <cmath>

#include "mrf3d/util/error.h"

namespace mrf3d::cli {

std::vector<double> parse_numbers(const std::string& text, std::size_t n, const std::string& option) {
  std::vector<double> values;
  const char* p = text.data();
  const char* end = p + text.size();
  while (p < end) {
    double v = 0;
    auto [next, ec] = std::from_chars(p, end, v);
    if (ec != std::errc() || !std::isfinite(v)) break;
    values.push_back(v);
    p = next;
    if (p < end && *p != ',') break;
    if (p < end) ++p;
  }
  if (p != end || values.size() != n)
    throw UsageError(option + ": expected " + std::to_string(n) + " comma-separated numbers, got '" + text + "'");
  return values;
}

Eigen::Vector3d parse_vector3(const std::string& text, const std::string& option) {
  const auto v = parse_numbers(text, 3, option);
  return {v[0], v[1], v[2]};
}

CameraBox parse_box(const std::string& text, const std::string& option) {
  const auto v = parse_numbers(text, 6, option);
  CameraBox box{Eigen::Vector3f(v[0], v[1], v[2]), Eigen::Vector3f(v[3], v[4], v[5])};
  if ((box.min.array() >= box.max.array()).any())
    throw UsageError(option + ": each minimum must be below its maximum, got '" + text + "'");
  return box;
}

}  // namespace mrf3d::cli

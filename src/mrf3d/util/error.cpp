#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
std::string compose(const std::string& source, const std::string& position, const std::string& problem) {
  std::string s = source;
  if (!position.empty()) s += ": " + position;
  return s + ": " + problem;
}
}  // namespace

InputError::InputError(std::string source, std::string position, std::string problem)
    : Error(compose(source, position, problem)),
      source_(std::move(source)),
      position_(std::move(position)),
      problem_(std::move(problem)) {}

}  // namespace mrf3d

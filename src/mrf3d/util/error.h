#pragma once
// Error types shared by every module. The CLI maps Error to exit code 1 and UsageError to exit code 2.
#include <stdexcept>
#include <string>

namespace mrf3d {

// A runtime failure: bad input data, a failed write, a computation that cannot proceed.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Malformed input. what() reads "<source>: <position>: <problem>", e.g.
// "mesh.ply: line 12: face index 40 out of range (mesh has 12 vertices)".
// position may be empty ("<source>: <problem>").
class InputError : public Error {
 public:
  InputError(std::string source, std::string position, std::string problem);
  const std::string& source() const noexcept { return source_; }
  const std::string& position() const noexcept { return position_; }
  const std::string& problem() const noexcept { return problem_; }

 private:
  std::string source_;    // file name or argument name that is wrong
  std::string position_;  // "line 12", "byte 4096", "frame 3", or empty
  std::string problem_;   // what is wrong, in words
};

// A command line that cannot be obeyed (unknown option, missing argument, bad value).
class UsageError : public Error {
 public:
  using Error::Error;
};

}  // namespace mrf3d

#pragma once
// Helpers for the io tests: files from strings, and checks on InputError messages.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "mrf3d/util/error.h"
#include "test_data.h"

namespace mrf3d::test {

inline std::filesystem::path write_text(const std::filesystem::path& dir, const std::string& name,
                                        const std::string& bytes) {
  const std::filesystem::path p = dir / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

inline std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Runs f, which must throw mrf3d::InputError whose message contains every part.
template <class F>
void expect_input_error(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no InputError thrown (expected one mentioning '" << (parts.empty() ? "" : parts[0]) << "')";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const std::string& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "message: " << msg;
  }
}

// Big-endian / little-endian byte helpers for hand-built binary files.
template <class T>
void put(std::string& s, T v, bool big_endian = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(b, sizeof(T));
}

inline bool sanitized() { return std::getenv("MRF3D_SANITIZED") != nullptr; }

}  // namespace mrf3d::test

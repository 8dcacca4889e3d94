#pragma once
// Wall-clock seconds since a steady_clock time point (the timings printed by commands and benchmarks).
#include <chrono>

namespace mrf3d {

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace mrf3d

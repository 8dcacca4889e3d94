#pragma once
// A progress bar on stderr for long work. Silent unless stderr is a terminal, so logs and CI stay clean.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <string>

namespace mrf3d {

class ProgressBar {
 public:
  // label: what is being done ("capture"); total: number of steps.
  ProgressBar(std::string label, std::size_t total);
  ~ProgressBar();  // finishes the line
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // Marks n more steps done. Thread-safe; redraws at most ~10 times a second.
  void advance(std::size_t n = 1);

  // True when stderr is a terminal (the bar is drawn at all).
  static bool enabled();

 private:
  void draw(std::size_t done);
  std::string label_;                            // shown before the bar
  std::size_t total_;                            // steps in all
  std::atomic<std::size_t> done_{0};             // steps done so far
  std::atomic<long long> last_draw_ns_{0};       // time of the last redraw
  std::chrono::steady_clock::time_point start_;  // for the rate and ETA
  bool enabled_;                                 // stderr is a terminal
};

}  // namespace mrf3d

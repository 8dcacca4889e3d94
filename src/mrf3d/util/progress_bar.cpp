#include "mrf3d/util/progress_bar.h"

#include <unistd.h>

#include <cstdio>

namespace mrf3d {

bool ProgressBar::enabled() { return ::isatty(STDERR_FILENO) == 1; }

ProgressBar::ProgressBar(std::string label, std::size_t total)
    : label_(std::move(label)), total_(total), start_(std::chrono::steady_clock::now()), enabled_(enabled()) {
  if (enabled_) draw(0);
}

ProgressBar::~ProgressBar() {
  if (!enabled_) return;
  draw(done_.load());
  std::fputc('\n', stderr);
}

void ProgressBar::advance(std::size_t n) {
  const std::size_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  const long long now =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start_).count();
  long long last = last_draw_ns_.load();
  if (now - last < 100'000'000 && done < total_) return;
  if (!last_draw_ns_.compare_exchange_strong(last, now)) return;
  draw(done);
}

void ProgressBar::draw(std::size_t done) {
  constexpr int kWidth = 30;
  const double frac = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
  const int filled = static_cast<int>(frac * kWidth);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double eta = frac > 0 ? secs * (1.0 - frac) / frac : 0.0;
  char bar[kWidth + 1];
  for (int i = 0; i < kWidth; ++i) bar[i] = i < filled ? '#' : '.';
  bar[kWidth] = '\0';
  std::fprintf(stderr, "\r%s [%s] %zu/%zu %5.1fs eta %5.1fs", label_.c_str(), bar, done, total_, secs, eta);
  std::fflush(stderr);
}

}  // namespace mrf3d

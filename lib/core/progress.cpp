// Progress: throttled redraw (10 Hz) with elapsed time and an estimate of time left.
#include "core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "core/error.h"

namespace icheat {

Progress::Progress(std::string label, std::uint64_t total)
    : label_(std::move(label)), total_(total ? total : 1), enabled_(!is_quiet() && ::isatty(2)) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

Progress::~Progress() { finish(); }

void Progress::advance(std::uint64_t n) {
  std::uint64_t done = done_.fetch_add(n) + n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  draw(done);
}

void Progress::draw(std::uint64_t done) {
  double fraction = std::min(1.0, double(done) / double(total_));
  double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  double left = fraction > 0 ? elapsed * (1 - fraction) / fraction : 0;
  int width = 30, filled = int(fraction * width);
  std::fprintf(stderr, "\r%s: %s [%.*s%*s] %5.1f%% %6.1fs elapsed, %6.1fs left", tool_name().c_str(),
               label_.c_str(), filled, "==============================", width - filled, "", 100 * fraction,
               elapsed, left);
  std::fflush(stderr);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  draw(total_);
  std::fprintf(stderr, "\n");
}

}  // namespace icheat

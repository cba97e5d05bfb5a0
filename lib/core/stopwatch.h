// Wall-clock timing for the figures tools report (never for anything that changes output).
#pragma once

#include <chrono>
#include <ctime>

namespace icheat {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// CPU seconds of the whole process (all threads) so far: beside wall time on a machine shared with other jobs.
inline double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

}  // namespace icheat

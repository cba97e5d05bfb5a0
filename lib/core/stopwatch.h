// Wall-clock timing for the figures tools report (never for anything that changes output).
#pragma once

#include <chrono>

namespace icheat {

using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace icheat

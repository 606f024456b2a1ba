#pragma once
// The one clock of rasr's timings: the stage seconds in reports and summaries, the profile's
// regions and the benchmarks' figures all read the steady clock through seconds_since, so two
// figures are always comparable (never the wall clock, which jumps with NTP).
#include <chrono>

namespace rasr {

using Clock = std::chrono::steady_clock;

// Seconds on the steady clock since `start`.
inline double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace rasr

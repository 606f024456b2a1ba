// rasr/clock.hpp: seconds_since reads the steady clock, in seconds.
#include <catch2/catch.hpp>

#include <chrono>

#include "rasr/clock.hpp"

TEST_CASE("seconds_since: seconds from a past point of the steady clock") {
  using namespace std::chrono_literals;
  static_assert(std::is_same<rasr::Clock, std::chrono::steady_clock>::value, "timings use the steady clock");
  const auto start = rasr::Clock::now() - 1500ms;
  const double s = rasr::seconds_since(start);
  CHECK(s >= 1.5);           // seconds, not milliseconds or ticks
  CHECK(s < 1.5 + 3600.0);   // and not from the clock's epoch
  const auto later = rasr::Clock::now() + 2s;
  CHECK(rasr::seconds_since(later) < 0.0);  // signed: a point ahead gives a negative count
}

#pragma once
// Calibrated uncertainty of a command: per calibration regime, the bounds of the signed
// distance error (truth - distance_continuous_m, metres) and of the heading error
// (wrap180(truth - heading_continuous_deg), degrees) that rasr-fit's split-conformal step found
// (rasr/fit/conformal.hpp): the continuous estimates, whose errors are not tied to a grid,
// and the intervals they give a command. Pure values; the "intervals" entry of
// lastmeter_config.json is read and written by rasr::io (rasr/io/config.hpp).
//
// Lookup: a regime (bucket x sign x spread segment) with its own bounds uses them; one that had
// too few conformal rows (fewer than min_rows) uses its bucket's pooled bounds, and a bucket
// with too few rows the global ones. The level used is reported ("regime", "bucket", "global").
#include <cstddef>
#include <optional>
#include <vector>

#include "rasr/command.hpp"

namespace rasr {

// Bounds of the two errors, as offsets from the continuous estimate: the truth lies in
// [distance_continuous_m + distance.lo, distance_continuous_m + distance.hi] with the table's
// coverage (and the heading likewise, modulo 360).
struct ErrorBounds {
  Interval distance_m;
  Interval heading_deg;
  std::size_t rows = 0;  // conformal rows they were computed from
};

struct RegimeBounds {
  std::size_t bucket = 0;
  bool positive = true;                // sign of the stacked distance r
  std::optional<std::size_t> segment;  // spread segment, when the cell is segmented
  ErrorBounds bounds;
};

enum class BoundsLevel { regime, bucket, global };

constexpr const char* bounds_level_name(BoundsLevel level) noexcept {
  switch (level) {
    case BoundsLevel::regime: return "regime";
    case BoundsLevel::bucket: return "bucket";
    case BoundsLevel::global: break;
  }
  return "global";
}

struct CommandIntervals {
  double coverage = 0.9;      // nominal coverage of each interval
  std::size_t min_rows = 0;   // a regime or bucket with fewer conformal rows is pooled upward
  ErrorBounds global;
  std::vector<std::optional<ErrorBounds>> buckets;  // per stacker bucket; empty: pooled to global
  std::vector<RegimeBounds> regimes;                // only regimes with at least min_rows rows

  const ErrorBounds& lookup(std::size_t bucket, bool positive, const std::optional<std::size_t>& segment,
                            BoundsLevel* level = nullptr) const noexcept {
    for (const RegimeBounds& r : regimes) {
      if (r.bucket == bucket && r.positive == positive && r.segment == segment) {
        if (level) *level = BoundsLevel::regime;
        return r.bounds;
      }
    }
    if (bucket < buckets.size() && buckets[bucket]) {
      if (level) *level = BoundsLevel::bucket;
      return *buckets[bucket];
    }
    if (level) *level = BoundsLevel::global;
    return global;
  }

  // Sets the command's two intervals from the bounds of its regime.
  void apply(Command& c, std::size_t bucket, bool positive, const std::optional<std::size_t>& segment) const noexcept {
    const ErrorBounds& b = lookup(bucket, positive, segment);
    c.distance_interval_m =
        Interval{c.distance_continuous_m + b.distance_m.lo, c.distance_continuous_m + b.distance_m.hi};
    c.heading_interval_deg =
        Interval{c.heading_continuous_deg + b.heading_deg.lo, c.heading_continuous_deg + b.heading_deg.hi};
  }
};

}  // namespace rasr

#pragma once
// PairUAV scoring. For N pairs with predictions (h^, d^) and labels (h, d):
//   distance_rel_error = mean |d^ - d| / max(|d|, distance_floor)
//   angle_rel_error    = mean |wrap180(h^ - h)| / max(|h|, angle_floor)
//   final_score        = (distance_rel_error + angle_rel_error) / 2
// with both floors 0.5 by default (the challenge's), plus the plain mean absolute errors.
#include <cmath>
#include <cstddef>

#include "rasr/detail/exact.hpp"
#include "rasr/heading.hpp"

RASR_EXACT_BEGIN

namespace rasr {

struct MetricsOptions {
  double distance_floor = 0.5;  // metres
  double angle_floor = 0.5;     // degrees
};

struct Metrics {
  std::size_t count = 0;
  double distance_rel_error = 0;
  double angle_rel_error = 0;
  double final_score = 0;
  double distance_mae_m = 0;
  double heading_mae_deg = 0;
};

// Relative distance error of one pair.
inline double distance_relative_error(double predicted, double truth, double floor = 0.5) noexcept {
  return std::abs(predicted - truth) / std::max(std::abs(truth), floor);
}

// Absolute heading difference in degrees, taking the short way round: in [0, 180].
inline double heading_abs_difference(double predicted, double truth) noexcept {
  return std::abs(wrap180(predicted - truth));
}

inline double angle_relative_error(double predicted, double truth, double floor = 0.5) noexcept {
  return heading_abs_difference(predicted, truth) / std::max(std::abs(truth), floor);
}

// Streaming accumulation (sums in long double so millions of rows lose nothing).
class MetricsAccumulator {
 public:
  explicit MetricsAccumulator(MetricsOptions options = {}) : options_(options) {}

  void add(double heading_pred, double distance_pred, double heading_true, double distance_true) noexcept {
    ++count_;
    distance_rel_ += distance_relative_error(distance_pred, distance_true, options_.distance_floor);
    angle_rel_ += angle_relative_error(heading_pred, heading_true, options_.angle_floor);
    distance_abs_ += std::abs(distance_pred - distance_true);
    heading_abs_ += heading_abs_difference(heading_pred, heading_true);
  }

  Metrics result() const noexcept {
    Metrics m;
    m.count = count_;
    if (count_ == 0) return m;
    const long double n = static_cast<long double>(count_);
    m.distance_rel_error = static_cast<double>(distance_rel_ / n);
    m.angle_rel_error = static_cast<double>(angle_rel_ / n);
    m.final_score = (m.distance_rel_error + m.angle_rel_error) / 2.0;
    m.distance_mae_m = static_cast<double>(distance_abs_ / n);
    m.heading_mae_deg = static_cast<double>(heading_abs_ / n);
    return m;
  }

 private:
  MetricsOptions options_;
  std::size_t count_ = 0;
  long double distance_rel_ = 0, angle_rel_ = 0, distance_abs_ = 0, heading_abs_ = 0;
};

}  // namespace rasr

RASR_EXACT_END

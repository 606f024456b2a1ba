#pragma once
// The global scale calibration baseline of the ablation: one affine map d = a * p + b of one
// range proxy p for all rows, minimising the mean relative error (unsnapped). For a fixed a the
// best b is the weighted median of d_i - a p_i (weights 1 / max(|d_i|, 0.5)); the remaining
// function of a is convex, so a golden-section search finds it. The snapped ("protocol") variant
// is fit_affine_snap on the same proxy.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/fit/table.hpp"

namespace rasr::fit {

// The weighted median: the smallest value v with sum(weights of values <= v) >= half the total.
inline double weighted_median(const std::vector<double>& values, const std::vector<double>& weights) {
  if (values.empty() || values.size() != weights.size()) throw InvalidArgument("weighted_median: bad sizes");
  std::vector<std::size_t> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return values[a] < values[b]; });
  const double total = std::accumulate(weights.begin(), weights.end(), 0.0);
  double running = 0;
  for (std::size_t i : order) {
    running += weights[i];
    if (running >= 0.5 * total) return values[i];
  }
  return values[order.back()];
}

struct LinearMap {
  double scale = 1;
  double bias = 0;
  double operator()(double p) const noexcept { return p * scale + bias; }
};

struct GlobalAffineFit {
  LinearMap map;
  double objective = 0;
};

inline double linear_objective(const LinearMap& map, const std::vector<double>& p, const std::vector<double>& d) {
  double total = 0;
  for (std::size_t i = 0; i < p.size(); ++i) total += relative_distance_error(map(p[i]), d[i]);
  return p.empty() ? 0 : total / static_cast<double>(p.size());
}

inline GlobalAffineFit fit_global_affine(const std::vector<double>& p, const std::vector<double>& d,
                                         double scale_min = 0.5, double scale_max = 1.5, int iterations = 40) {
  if (p.size() != d.size() || p.empty()) throw InvalidArgument("fit_global_affine: need equal, non-empty columns");
  std::vector<double> inv(d.size()), residual(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) inv[i] = 1.0 / std::max(std::abs(d[i]), kRelativeFloor);
  auto best_for = [&](double a) {
    for (std::size_t i = 0; i < d.size(); ++i) residual[i] = d[i] - a * p[i];
    LinearMap map{a, weighted_median(residual, inv)};
    return GlobalAffineFit{map, linear_objective(map, p, d)};
  };
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = scale_min, hi = scale_max;
  double x1 = hi - phi * (hi - lo), x2 = lo + phi * (hi - lo);
  GlobalAffineFit f1 = best_for(x1), f2 = best_for(x2);
  for (int it = 0; it < iterations; ++it) {
    if (f1.objective <= f2.objective) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - phi * (hi - lo);
      f1 = best_for(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + phi * (hi - lo);
      f2 = best_for(x2);
    }
  }
  return f1.objective <= f2.objective ? f1 : f2;
}

}  // namespace rasr::fit

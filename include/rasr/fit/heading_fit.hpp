#pragma once
// Fitting the heading output transform wrap180(snap(scale * phi + bias)) on the angle error
// mean |wrap180(out - h)| / max(|h|, 0.5). For each candidate snap step the scale is searched
// on a grid and the bias exactly (sweep_bias: the snapped output is piecewise constant in the
// bias). The unsnapped candidate takes, per scale, the weighted median of the wrapped residuals
// as its bias (the minimiser of the linear part of the objective).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/fit/baseline.hpp"
#include "rasr/fit/bias_sweep.hpp"
#include "rasr/heading.hpp"

namespace rasr::fit {

struct HeadingFitOptions {
  ScaleGrid scales{0.97, 1.03, 0.002, 0.0005};
  double bias_min = -10.0;
  double bias_max = 10.0;
  std::vector<double> snap_steps = {0.0, 4.0, 5.0, 10.0, 20.0};  // 0: no snapping
  double snap_offset = 0.0;
};

struct HeadingFit {
  HeadingTransform<double> transform;
  double objective = 0;  // mean angle_rel_error
  // Per candidate snap step: the best objective found with it.
  std::vector<std::pair<double, double>> per_step;
};

inline double heading_objective(const HeadingTransform<double>& t, const std::vector<double>& phi,
                                const std::vector<double>& h) {
  if (phi.empty()) return 0;
  double total = 0;
  for (std::size_t i = 0; i < phi.size(); ++i) total += relative_angle_error(t(phi[i]), h[i]);
  return total / static_cast<double>(phi.size());
}

inline HeadingFit fit_heading_transform(const std::vector<double>& phi, const std::vector<double>& h,
                                        const HeadingFitOptions& options = {}) {
  if (phi.size() != h.size()) throw InvalidArgument("fit_heading_transform: phi and h differ in size");
  if (phi.empty()) throw InvalidArgument("fit_heading_transform: no rows");
  const std::size_t n = phi.size();
  std::vector<double> inv(n);
  for (std::size_t i = 0; i < n; ++i) inv[i] = 1.0 / std::max(std::abs(h[i]), kRelativeFloor);
  HeadingFit best;
  best.objective = std::numeric_limits<double>::infinity();
  std::vector<double> shifted(n), residual(n);
  for (double step : options.snap_steps) {
    HeadingTransform<double> t;
    t.wrap = true;
    double objective = 0;
    if (step > 0) {
      t.snap_step = step;
      t.snap_offset = options.snap_offset;
      // wrap180(wrap180(v) - h) equals wrap180(v - h); a floor-based wrap is enough inside the
      // search (the chosen transform is scored exactly afterwards).
      auto err = [&](std::size_t i, std::int64_t k) {
        const double e = static_cast<double>(k) * step + options.snap_offset - h[i] + 180.0;
        return std::abs(e - 360.0 * std::floor(e * (1.0 / 360.0)) - 180.0) * inv[i];
      };
      const auto [scale, result] = options.scales.search([&](double s) {
        for (std::size_t i = 0; i < n; ++i) shifted[i] = phi[i] * s;
        return sweep_bias(shifted, step, options.snap_offset, options.bias_min, options.bias_max, err);
      });
      t.scale = scale;
      t.bias = result.bias;
    } else {
      const auto [scale, result] = options.scales.search([&](double s) {
        for (std::size_t i = 0; i < n; ++i) residual[i] = wrap180(h[i] - phi[i] * s);
        const double c = std::clamp(weighted_median(residual, inv), options.bias_min, options.bias_max);
        HeadingTransform<double> trial;
        trial.scale = s;
        trial.bias = c;
        return SweepResult{c, heading_objective(trial, phi, h)};
      });
      t.scale = scale;
      t.bias = result.bias;
    }
    objective = heading_objective(t, phi, h);
    best.per_step.emplace_back(step, objective);
    if (objective < best.objective) {
      best.objective = objective;
      best.transform = t;
    }
  }
  return best;
}

}  // namespace rasr::fit

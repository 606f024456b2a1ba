#pragma once
// Exact bias search for snapped affine rules, and the (scale, bias) fit built on it.
//
// For a fixed scale s, row i's output snap(s*r_i + c) is the grid value k_i(c)*step + offset with
// k_i(c) = round_half_even((s*r_i + c - offset) / step): a step function of the bias c that goes
// up by one at c = (k + 1/2)*step + offset - s*r_i. The mean error is therefore piecewise
// constant in c, changing only at those breakpoints. sweep_bias() sorts each row's first
// breakpoint once (later ones repeat every `step`), walks all breakpoints in [bias_min, bias_max]
// in order while updating the objective incrementally, and returns the midpoint of the best
// interval (midpoints, not the breakpoints themselves, so a rounding tie can never decide the
// result). Cost: O(n log n + n * (bias_max - bias_min) / step) per scale, instead of one full
// pass per trial bias.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "rasr/calibrator.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/baseline.hpp"
#include "rasr/fit/table.hpp"

namespace rasr::fit {

struct SweepResult {
  double bias = 0;
  double objective = 0;  // mean over rows of err(i, k_i(bias))
};

// `shifted[i]` = s * r_i (the affine value before the bias). `err(i, k)` is row i's error when
// its output is grid index k (value k*step + offset); it must not depend on c otherwise.
namespace detail {
// Sorts (breakpoint, row) pairs whose breakpoints lie in [lo, lo + step] (up to rounding): one
// counting pass into n bins, then a small sort per bin, so the sweep costs O(n) on average
// instead of O(n log n).
inline void sort_first_breakpoints(std::vector<std::pair<double, std::uint32_t>>& v, double lo, double step) {
  const std::size_t n = v.size();
  if (n < 64) {
    std::sort(v.begin(), v.end());
    return;
  }
  const double scale = static_cast<double>(n) / step;
  auto bin_of = [&](double b) {
    const double x = (b - lo) * scale;
    return x <= 0 ? std::size_t{0} : std::min(n - 1, static_cast<std::size_t>(x));
  };
  std::vector<std::uint32_t> start(n + 1, 0);
  for (const auto& e : v) ++start[bin_of(e.first) + 1];
  for (std::size_t j = 0; j < n; ++j) start[j + 1] += start[j];
  std::vector<std::pair<double, std::uint32_t>> out(n);
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (const auto& e : v) out[fill[bin_of(e.first)]++] = e;
  for (std::size_t j = 0; j < n; ++j) {
    if (start[j + 1] - start[j] > 1) std::sort(out.begin() + start[j], out.begin() + start[j + 1]);
  }
  v.swap(out);
}
}  // namespace detail

template <class Err>
SweepResult sweep_bias(const std::vector<double>& shifted, double step, double offset, double bias_min,
                       double bias_max, Err&& err) {
  if (!(step > 0) || !std::isfinite(step)) throw InvalidArgument("sweep_bias: step must be finite and > 0");
  if (!(bias_max >= bias_min)) throw InvalidArgument("sweep_bias: bias_max < bias_min");
  const std::size_t n = shifted.size();
  if (n == 0) return {0.5 * (bias_min + bias_max), 0};
  std::vector<std::int64_t> k0(n);
  std::vector<std::pair<double, std::uint32_t>> first(n);
  double total = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double k = round_half_even((shifted[i] + bias_min - offset) / step);
    k0[i] = static_cast<std::int64_t>(k);
    total += err(i, k0[i]);
    first[i] = {(k + 0.5) * step + offset - shifted[i], static_cast<std::uint32_t>(i)};
  }
  detail::sort_first_breakpoints(first, bias_min, step);
  double best = total, best_bias = bias_min;
  double current = total;
  const std::size_t periods = static_cast<std::size_t>(std::ceil((bias_max - bias_min) / step)) + 1;
  const std::size_t events = periods * n;
  auto position = [&](std::size_t e) { return first[e % n].first + static_cast<double>(e / n) * step; };
  for (std::size_t e = 0; e < events; ++e) {
    const double b = position(e);
    if (b > bias_max) {
      // Later events of this period are beyond the window too; skip to the next period.
      const std::size_t next_period = (e / n + 1) * n;
      if (next_period >= events || position(next_period) > bias_max) break;
      e = next_period - 1;
      continue;
    }
    const std::size_t i = first[e % n].second;
    const std::int64_t j = static_cast<std::int64_t>(e / n);
    current += err(i, k0[i] + j + 1) - err(i, k0[i] + j);
    double next = bias_max;
    if (e + 1 < events) next = std::min(next, position(e + 1));
    if (next > b && current < best) {
      best = current;
      best_bias = 0.5 * (b + next);
    }
  }
  return {best_bias, best / static_cast<double>(n)};
}

// The snapped-objective error of a distance row: |k*step + offset - d| / max(|d|, 0.5).
struct SnappedDistanceError {
  const std::vector<double>* truth;
  std::vector<double> inv;  // 1 / max(|d|, 0.5)
  double step, offset;
  SnappedDistanceError(const std::vector<double>& d, double step_, double offset_)
      : truth(&d), inv(d.size()), step(step_), offset(offset_) {
    for (std::size_t i = 0; i < d.size(); ++i) inv[i] = 1.0 / std::max(std::abs(d[i]), kRelativeFloor);
  }
  double operator()(std::size_t i, std::int64_t k) const noexcept {
    return std::abs(static_cast<double>(k) * step + offset - (*truth)[i]) * inv[i];
  }
};

// Grid of scales searched by the snapped fits: every `coarse` step in [min, max], then every
// `fine` step within one coarse step of the best. The distance fits read it as multipliers of
// their unconstrained scale (AffineFitOptions), the heading fit as the scale itself.
struct ScaleGrid {
  double min = 0.90;
  double max = 1.10;
  double coarse = 0.005;
  double fine = 0.001;

  void validate() const {
    if (!(min > 0 && max >= min && coarse > 0 && fine > 0) || !std::isfinite(max)) {
      throw InvalidArgument("scale grid must have 0 < min <= max and positive steps");
    }
  }
  // Searches `objective(scale) -> SweepResult`; returns {scale, result}.
  template <class F>
  std::pair<double, SweepResult> search(F&& objective) const {
    validate();
    double best_scale = min;
    SweepResult best{0, std::numeric_limits<double>::infinity()};
    auto consider = [&](double s) {
      const SweepResult r = objective(s);
      if (r.objective < best.objective) {
        best = r;
        best_scale = s;
      }
    };
    const std::size_t count = static_cast<std::size_t>(std::floor((max - min) / coarse + 1e-9)) + 1;
    for (std::size_t j = 0; j < count; ++j) consider(min + static_cast<double>(j) * coarse);
    const double centre = best_scale;
    const int half = static_cast<int>(std::floor(coarse / fine + 1e-9));
    for (int j = -half; j <= half; ++j) {
      const double s = centre + j * fine;
      if (j != 0 && s >= min - 1e-12 && s <= max + 1e-12) consider(s);
    }
    return {best_scale, best};
  }
};

// The snapped affine fits search around their data's own unconstrained fit, never a fixed
// window: fit_global_affine (unsnapped, no scale bounds) gives (a0, b0), then the scale runs over
// a0 * [scales.min, scales.max] and the bias over b0 + [bias_min, bias_max]. Multiplying r by a
// factor k divides a0 and every trial scale by k and leaves b0 and the bias window (metres of
// the truth) as they are, so the fit follows the estimate's scale.
struct AffineFitOptions {
  ScaleGrid scales;          // multipliers of the unconstrained scale a0
  double bias_min = -5.0;    // metres, added to the unconstrained bias b0
  double bias_max = 5.0;
  double step = 2.5;
  double offset = 0.0;
};

struct AffineFit {
  AffineSnap<double> rule;
  double objective = 0;  // mean relative error of the snapped output
  std::size_t rows = 0;
};

// Mean relative distance error of snap(scale * r + bias) on (r, d), evaluated directly.
inline double snapped_objective(const AffineSnap<double>& rule, const std::vector<double>& r,
                                const std::vector<double>& d) {
  if (r.empty()) return 0;
  double total = 0;
  for (std::size_t i = 0; i < r.size(); ++i) total += relative_distance_error(rule(r[i]), d[i]);
  return total / static_cast<double>(r.size());
}

// The (scale, bias) of snap(scale * r + bias) minimising the mean relative error on (r, d):
// scale on the grid relative to the unconstrained fit, bias exactly by sweep_bias.
inline AffineFit fit_affine_snap(const std::vector<double>& r, const std::vector<double>& d,
                                 const AffineFitOptions& options = {}) {
  if (r.size() != d.size()) throw InvalidArgument("fit_affine_snap: r and d differ in size");
  AffineFit fit;
  fit.rows = r.size();
  fit.rule.step = options.step;
  fit.rule.offset = options.offset;
  if (r.empty()) return fit;
  const LinearMap first = fit_global_affine(r, d).map;
  const SnappedDistanceError err(d, options.step, options.offset);
  std::vector<double> shifted(r.size());
  const auto [multiplier, result] = options.scales.search([&](double m) {
    for (std::size_t i = 0; i < r.size(); ++i) shifted[i] = r[i] * (first.scale * m);
    return sweep_bias(shifted, options.step, options.offset, first.bias + options.bias_min,
                      first.bias + options.bias_max, err);
  });
  fit.rule.scale = first.scale * multiplier;
  fit.rule.bias = result.bias;
  fit.objective = snapped_objective(fit.rule, r, d);
  return fit;
}

}  // namespace rasr::fit

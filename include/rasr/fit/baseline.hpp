#pragma once
// The global scale calibration baseline of the ablation: one affine map d = a * p + b of one
// range proxy p for all rows, minimising the mean relative error (unsnapped). For a fixed a the
// best b is the weighted median of d_i - a p_i (weights 1 / max(|d_i|, 0.5)); the remaining
// function of a is convex, so the scale is found without a window: a bracket grown from the best
// pure scale (the weighted median of d_i / p_i, weights |p_i| / max(|d_i|, 0.5)) until the
// objective rises on both sides, then golden-section search inside it. Multiplying p by any
// factor k divides every scale this visits by k, so the fit follows the proxy's scale. The
// snapped ("protocol") variant is fit_affine_snap (bias_sweep.hpp), which starts from this fit.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/fit/table.hpp"

namespace rasr::fit {

// The weighted median: the smallest value v with sum(weights of values <= v) >= half the total.
// Expected linear time (selection, not a sort): the affine fits call it once per trial scale.
inline double weighted_median(const std::vector<double>& values, const std::vector<double>& weights) {
  if (values.empty() || values.size() != weights.size()) throw InvalidArgument("weighted_median: bad sizes");
  std::vector<std::pair<double, double>> vw(values.size());
  double total = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    vw[i] = {values[i], weights[i]};
    total += weights[i];
  }
  const double half = 0.5 * total;
  auto lo = vw.begin(), hi = vw.end();
  double below = 0;  // weight of the values known to precede [lo, hi)
  while (hi - lo > 1) {
    const auto mid = lo + (hi - lo) / 2;
    std::nth_element(lo, mid, hi, [](const auto& a, const auto& b) { return a.first < b.first; });
    double left = 0;
    for (auto it = lo; it != mid; ++it) left += it->second;
    if (below + left >= half) {
      hi = mid;
    } else if (below + left + mid->second >= half) {
      return mid->first;
    } else {
      below += left + mid->second;
      lo = mid + 1;
    }
  }
  return lo != vw.end() ? lo->first : std::max_element(vw.begin(), vw.end())->first;
}

// The best pure scale a of d ~ a * p, minimising sum |a p_i - d_i| / max(|d_i|, 0.5): the
// weighted median of d_i / p_i with weights |p_i| / max(|d_i|, 0.5). 0 when every p_i is 0 or
// not finite. Exactly equivariant: p times k gives the scale divided by k.
inline double best_pure_scale(const std::vector<double>& p, const std::vector<double>& d) {
  if (p.size() != d.size()) throw InvalidArgument("best_pure_scale: p and d differ in size");
  std::vector<double> ratio, weight;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p[i] != 0 && std::isfinite(p[i])) {
      ratio.push_back(d[i] / p[i]);
      weight.push_back(std::abs(p[i]) / std::max(std::abs(d[i]), kRelativeFloor));
    }
  }
  return ratio.empty() ? 0.0 : weighted_median(ratio, weight);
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

// `relative_tolerance`: the golden-section search stops once its bracket is narrower than this
// share of the scale (or after `max_iterations`).
inline GlobalAffineFit fit_global_affine(const std::vector<double>& p, const std::vector<double>& d,
                                         double relative_tolerance = 1e-7, int max_iterations = 200) {
  if (p.size() != d.size() || p.empty()) throw InvalidArgument("fit_global_affine: need equal, non-empty columns");
  const std::size_t n = d.size();
  std::vector<double> inv(n), residual(n);
  for (std::size_t i = 0; i < n; ++i) inv[i] = 1.0 / std::max(std::abs(d[i]), kRelativeFloor);
  auto best_for = [&](double a) {
    for (std::size_t i = 0; i < n; ++i) residual[i] = d[i] - a * p[i];
    LinearMap map{a, weighted_median(residual, inv)};
    return GlobalAffineFit{map, linear_objective(map, p, d)};
  };
  const double start = best_pure_scale(p, d);
  // The bracket's first step: a quarter of the start, or of the typical |d| / |p| when it is 0.
  double step = 0.25 * std::abs(start);
  if (!(step > 0)) {
    std::vector<double> magnitude_d, magnitude_p;
    for (std::size_t i = 0; i < n; ++i) {
      if (p[i] != 0 && std::isfinite(p[i])) magnitude_d.push_back(std::abs(d[i])), magnitude_p.push_back(std::abs(p[i]));
    }
    if (magnitude_p.empty()) return best_for(0.0);  // p carries no information: the best constant
    const std::vector<double> ones(magnitude_p.size(), 1.0);
    const double typical = weighted_median(magnitude_d, ones) / weighted_median(magnitude_p, ones);
    step = 0.25 * (typical > 0 ? typical : 1.0);
  }

  // Bracket [a, c] around b with f(b) <= f(a), f(c).
  GlobalAffineFit fb = best_for(start);
  double b = start, a = start - step, c = start + step;
  GlobalAffineFit fa = best_for(a), fc = best_for(c);
  for (int grow = 0; grow < 64 && (fa.objective < fb.objective || fc.objective < fb.objective); ++grow) {
    step *= 2;
    if (fc.objective < fa.objective) {
      a = b, fa = fb;
      b = c, fb = fc;
      c = b + step, fc = best_for(c);
    } else {
      c = b, fc = fb;
      b = a, fb = fa;
      a = b - step, fa = best_for(a);
    }
  }
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double lo = a, hi = c;
  double x1 = hi - phi * (hi - lo), x2 = lo + phi * (hi - lo);
  GlobalAffineFit f1 = best_for(x1), f2 = best_for(x2);
  GlobalAffineFit best = fb;
  for (int it = 0; it < max_iterations && hi - lo > relative_tolerance * std::max(std::abs(b), 1e-300); ++it) {
    if (f1.objective <= f2.objective) {
      hi = x2, x2 = x1, f2 = f1;
      x1 = hi - phi * (hi - lo), f1 = best_for(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2;
      x2 = lo + phi * (hi - lo), f2 = best_for(x2);
    }
  }
  for (const GlobalAffineFit* f : {&f1, &f2})
    if (f->objective < best.objective) best = *f;
  return best;
}

}  // namespace rasr::fit

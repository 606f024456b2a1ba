#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "rasr/fit/bias_sweep.hpp"
#include "rasr/fit/synthetic.hpp"

using namespace rasr::fit;

namespace {

// Brute force: the objective at every midpoint between consecutive breakpoints, evaluated with
// the production AffineSnap rule itself.
double brute_force(const std::vector<double>& r, const std::vector<double>& d, double scale, double step, double lo,
                   double hi, double* best_bias) {
  std::vector<double> points = {lo, hi};
  for (double x : r) {
    const double a = x * scale;
    for (int k = -200; k <= 200; ++k) {
      const double b = (k + 0.5) * step - a;
      if (b > lo && b < hi) points.push_back(b);
    }
  }
  std::sort(points.begin(), points.end());
  double best = 1e300;
  auto eval = [&](double c) {
    rasr::AffineSnap<double> rule{scale, c, step, 0.0};
    const double v = snapped_objective(rule, r, d);
    if (v < best) best = v, *best_bias = c;
  };
  eval(lo);
  for (std::size_t j = 0; j + 1 < points.size(); ++j)
    if (points[j + 1] > points[j]) eval(0.5 * (points[j] + points[j + 1]));
  return best;
}

}  // namespace

TEST_CASE("the bias sweep equals brute force on small problems") {
  SplitMix rng(5);
  for (int trial = 0; trial < 40; ++trial) {
    const std::size_t n = 3 + static_cast<std::size_t>(trial);
    std::vector<double> r(n), d(n);
    for (std::size_t i = 0; i < n; ++i) {
      d[i] = -0.5 * static_cast<double>(static_cast<int>(rng.below(121)) - 60);
      r[i] = d[i] * (1 + 0.1 * rng.normal()) + rng.normal();
    }
    const double scale = 0.9 + 0.2 * rng.uniform();
    const double step = trial % 2 ? 2.5 : 1.0;
    const SnappedDistanceError err(d, step, 0.0);
    std::vector<double> shifted(n);
    for (std::size_t i = 0; i < n; ++i) shifted[i] = r[i] * scale;
    const SweepResult sweep = sweep_bias(shifted, step, 0.0, -4.0, 4.0, err);
    double brute_bias = 0;
    const double brute = brute_force(r, d, scale, step, -4.0, 4.0, &brute_bias);
    INFO("trial " << trial);
    REQUIRE(sweep.objective == Approx(brute).margin(1e-12));
    // The returned bias really attains the objective.
    REQUIRE(snapped_objective({scale, sweep.bias, step, 0.0}, r, d) == Approx(sweep.objective).margin(1e-12));
    REQUIRE(sweep.bias >= -4.0);
    REQUIRE(sweep.bias <= 4.0);
    // And no bias on a dense grid does better.
    for (double c = -4.0; c <= 4.0; c += 0.0137) {
      REQUIRE(snapped_objective({scale, c, step, 0.0}, r, d) >= sweep.objective - 1e-12);
    }
  }
}

TEST_CASE("fit_affine_snap recovers a known scale and bias") {
  // r = (d - 0.6) / 1.02 exactly: snap(1.02 r + 0.6) = snap(d) = d for d on the 2.5 grid.
  std::vector<double> r, d;
  for (int j = -40; j <= 40; ++j) {
    d.push_back(2.5 * j);
    r.push_back((2.5 * j - 0.6) / 1.02);
  }
  AffineFitOptions options;
  const AffineFit fit = fit_affine_snap(r, d, options);
  REQUIRE(fit.objective == 0.0);
  // Every scale within about 1% of 1.02 snaps all rows exactly: the fit may return any of them.
  REQUIRE(fit.rule.scale == Approx(1.02).epsilon(0.02));
  REQUIRE(fit.rule.step == 2.5);
  REQUIRE(snapped_objective(fit.rule, r, d) == 0.0);
}

TEST_CASE("fit_affine_snap follows the estimate's scale and bias beyond any fixed window") {
  // d on the grid, r = k (d - 7.5) / 1.02: the rule is scale 1.02 / k and bias 7.5, far outside
  // [0.90, 1.10] x [-5, 5] m for most k.
  for (double k : {0.2, 0.5, 1.0, 3.0, 5.0, 40.0}) {
    std::vector<double> r, d;
    for (int j = -40; j <= 40; ++j) {
      d.push_back(2.5 * j);
      r.push_back(k * (2.5 * j - 7.5) / 1.02);
    }
    CAPTURE(k);
    const AffineFit fit = fit_affine_snap(r, d);
    CHECK(fit.objective == 0.0);
    CHECK(fit.rule.scale * k == Approx(1.02).epsilon(0.02));
  }
}

TEST_CASE("sweep arguments are checked") {
  const std::vector<double> x = {1.0};
  const std::vector<double> d = {1.0};
  const SnappedDistanceError err(d, 2.5, 0.0);
  REQUIRE_THROWS_AS(sweep_bias(x, 0.0, 0.0, -1, 1, err), rasr::InvalidArgument);
  REQUIRE_THROWS_AS(sweep_bias(x, 2.5, 0.0, 1, -1, err), rasr::InvalidArgument);
  ScaleGrid bad;
  bad.coarse = 0;
  REQUIRE_THROWS_AS(bad.validate(), rasr::InvalidArgument);
}

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "rasr/fit/baseline.hpp"

using namespace rasr::fit;

TEST_CASE("weighted median") {
  REQUIRE(weighted_median({3, 1, 2}, {1, 1, 1}) == 2);
  REQUIRE(weighted_median({1, 2, 3}, {1, 1, 5}) == 3);
  REQUIRE(weighted_median({5, -1}, {1, 1}) == -1);  // smallest value reaching half the weight
  REQUIRE_THROWS_AS(weighted_median({}, {}), rasr::InvalidArgument);
}

TEST_CASE("global affine calibration recovers an exact line and minimises the relative error") {
  std::vector<double> p, d;
  for (int i = -50; i <= 50; ++i) {
    d.push_back(i * 1.3);
    p.push_back((i * 1.3 - 0.7) / 0.93);
  }
  const GlobalAffineFit fit = fit_global_affine(p, d);
  CHECK(fit.map.scale == Approx(0.93).margin(1e-6));
  CHECK(fit.map.bias == Approx(0.7).margin(1e-5));
  CHECK(fit.objective == Approx(0.0).margin(1e-6));
  // With an outlier the L1 fit ignores it, unlike least squares.
  p.push_back(10);
  d.push_back(500);
  const GlobalAffineFit robust = fit_global_affine(p, d);
  CHECK(robust.map.scale == Approx(0.93).margin(1e-3));
  REQUIRE(robust.objective <= linear_objective({1.0, 0.0}, p, d));
}

TEST_CASE("the weighted median by selection equals the sorted definition") {
  std::vector<double> v, w;
  for (int i = 0; i < 301; ++i) {
    v.push_back(std::fmod(i * 37.0, 101.0) - 50.0);  // many ties
    w.push_back(1.0 + (i % 7));
  }
  std::vector<std::size_t> order(v.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
  double total = 0, running = 0, expected = 0;
  for (double x : w) total += x;
  for (std::size_t i : order) {
    running += w[i];
    if (running >= 0.5 * total) {
      expected = v[i];
      break;
    }
  }
  CHECK(weighted_median(v, w) == expected);
}

TEST_CASE("the global affine finds its scale wherever the data puts it") {
  // The same line at proxy scales far outside any fixed window: the fitted scale follows 1 / k.
  for (double k : {0.01, 0.2, 1.0, 5.0, 300.0, -2.0}) {
    std::vector<double> p, d;
    for (int i = -60; i <= 60; ++i) {
      const double truth = i * 1.7;
      d.push_back(truth);
      p.push_back(k * (truth - 0.4) / 0.93 + (i % 3 == 0 ? 0.05 * k : 0.0));
    }
    CAPTURE(k);
    const GlobalAffineFit fit = fit_global_affine(p, d);
    CHECK(fit.map.scale * k == Approx(0.93).epsilon(0.02));
    CHECK(fit.objective < 0.05);
    CHECK(best_pure_scale(p, d) * k == Approx(0.93).epsilon(0.05));
  }
  // A constant proxy carries no scale: the best constant, the median of d weighted 1 / max(|d|, 0.5).
  const GlobalAffineFit flat = fit_global_affine({0.0, 0.0, 0.0}, {1.0, 2.0, 4.0});
  CHECK(flat.map.scale == 0.0);
  CHECK(flat.map.bias == 1.0);
}

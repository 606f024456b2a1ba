#include <catch2/catch.hpp>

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

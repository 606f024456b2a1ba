#include <catch2/catch.hpp>

#include <cmath>

#include "rasr/fit/cut_points.hpp"

using namespace rasr::fit;

TEST_CASE("quantiles interpolate linearly as numpy.quantile") {
  const std::vector<double> v = {1, 2, 4, 8, 16};
  // numpy.quantile([1,2,4,8,16], [0, .1, .25, .5, .9, 1]) = [1, 1.4, 2, 4, 12.8, 16]
  CHECK(quantile_sorted(v, 0.0) == 1.0);
  CHECK(quantile_sorted(v, 0.1) == Approx(1.4).epsilon(1e-15));
  CHECK(quantile_sorted(v, 0.25) == 2.0);
  CHECK(quantile_sorted(v, 0.5) == 4.0);
  CHECK(quantile_sorted(v, 0.9) == Approx(12.8).epsilon(1e-15));
  CHECK(quantile_sorted(v, 1.0) == 16.0);
  REQUIRE_THROWS_AS(quantile_sorted({}, 0.5), rasr::InvalidArgument);
}

TEST_CASE("range cut points are quantiles of |proxy|") {
  std::vector<double> proxy;
  for (int i = 0; i <= 100; ++i) proxy.push_back(i % 2 ? -i : i);  // |proxy| = 0..100
  const auto cuts = range_cut_points(proxy, 4);
  REQUIRE(cuts == std::vector<double>{25, 50, 75});
  // Non-finite values are ignored; ties collapse when strictly increasing cuts are asked for.
  std::vector<double> tied(50, 3.0);
  tied.push_back(NAN);
  tied.push_back(9.0);
  REQUIRE(range_cut_points(tied, 5).size() == 1);
  REQUIRE(quantile_cuts(tied, 5, false).size() == 4);
}

TEST_CASE("explicit boundaries are checked") {
  REQUIRE_NOTHROW(check_cut_points({1, 2, 3}, "boundaries"));
  REQUIRE_THROWS_WITH(check_cut_points({1, 3, 3}, "boundaries"), Catch::Contains("boundaries must be strictly increasing: [2]"));
  REQUIRE_THROWS_WITH(check_cut_points({1, INFINITY}, "boundaries"), Catch::Contains("boundaries[1] is not finite"));
}

TEST_CASE("cut points from text: the paper's six, quantiles, or values") {
  CHECK(parse_cut_points("paper", "--cut-points") == std::vector<double>{5.6, 14.2, 33.7, 53.8, 77.4, 114.8});
  CHECK(parse_cut_points("quantile", "--cut-points").empty());
  CHECK(parse_cut_points("", "--cut-points").empty());
  CHECK(parse_cut_points("1.5,3,7e1", "--cut-points") == std::vector<double>{1.5, 3.0, 70.0});
  CHECK_THROWS_WITH(parse_cut_points("1,,3", "--cut-points"), Catch::Contains("--cut-points: \"\" is not a number"));
  CHECK_THROWS_WITH(parse_cut_points("1,2x", "--cut-points"), Catch::Contains("\"2x\""));
  CHECK_THROWS_WITH(parse_cut_points("3,1", "--cut-points"), Catch::Contains("strictly increasing"));
  CHECK_THROWS_AS(parse_cut_points("inf", "--cut-points"), rasr::InvalidArgument);
}

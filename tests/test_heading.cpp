#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "rasr/heading.hpp"

using rasr::wrap180;

TEST_CASE("wrap180 maps to [-180, 180) like the reference") {
  CHECK(wrap180(0.0) == 0.0);
  CHECK(wrap180(179.5) == 179.5);
  CHECK(wrap180(180.0) == -180.0);
  CHECK(wrap180(-180.0) == -180.0);
  CHECK(wrap180(360.0) == 0.0);
  CHECK(wrap180(-360.0) == 0.0);
  CHECK_FALSE(std::signbit(wrap180(-360.0)));
  CHECK(wrap180(540.0) == -180.0);
  CHECK(wrap180(-540.0) == -180.0);
  CHECK(wrap180(-181.0) == 179.0);
  CHECK(wrap180(-190.0) == 170.0);
  CHECK(wrap180(-316.242102) == Approx(43.757898).margin(1e-12));
  CHECK(wrap180(725.0) == 5.0);
}

TEST_CASE("python_mod has the divisor's sign") {
  CHECK(rasr::python_mod(-10.0, 360.0) == 350.0);
  CHECK(rasr::python_mod(370.0, 360.0) == 10.0);
  CHECK(rasr::python_mod(-720.0, 360.0) == 0.0);
  CHECK_FALSE(std::signbit(rasr::python_mod(-720.0, 360.0)));
}

TEST_CASE("released heading transform: wrap180(20 * round((1.014 * phi + 1.2) / 20))") {
  rasr::HeadingTransform<double> t;
  t.scale = 1.014;
  t.bias = 1.2;
  t.snap_step = 20.0;
  CHECK(t(0.0) == 0.0);
  CHECK(t(8.0) == 0.0);      // 9.312 / 20 = 0.47
  CHECK(t(9.0) == 20.0);     // 10.326 / 20 = 0.52
  CHECK(t(178.0) == -180.0); // 181.69 -> 180 -> wraps
  CHECK(t(-316.242102) == 40.0);
  CHECK(t(172.049531) == -180.0);
  // A tie at half a snap step goes to the even multiple (10 -> 0, 30 -> 40).
  rasr::HeadingTransform<double> tie;
  tie.snap_step = 20.0;
  CHECK(tie(10.0) == 0.0);
  CHECK(tie(30.0) == 40.0);
  CHECK(tie(-10.0) == 0.0);
  CHECK_FALSE(std::signbit(tie(-10.0)));
  // Without wrap the value is left as is.
  rasr::HeadingTransform<double> raw;
  raw.wrap = false;
  raw.bias = 400.0;
  CHECK(raw(0.0) == 400.0);
}

TEST_CASE("circular weighted ensemble") {
  const std::vector<double> h = {350.0, 10.0};
  const std::vector<double> w = {0.5, 0.5};
  CHECK(rasr::circular_mean_deg<double>(h, w) == Approx(0.0).margin(1e-9));
  const std::vector<double> h2 = {90.0, 180.0};
  const std::vector<double> w2 = {0.5, 0.5};
  CHECK(rasr::circular_mean_deg<double>(h2, w2) == Approx(135.0).margin(1e-9));
  const std::vector<double> h3 = {-90.0};
  const std::vector<double> w3 = {1.0};
  CHECK(rasr::circular_mean_deg<double>(h3, w3) == Approx(270.0).margin(1e-9));
  const std::vector<double> h4 = {10.0, 40.0};
  const std::vector<double> w4 = {0.75, 0.25};
  const double expect = std::atan2(0.75 * std::sin(10 * M_PI / 180) + 0.25 * std::sin(40 * M_PI / 180),
                                   0.75 * std::cos(10 * M_PI / 180) + 0.25 * std::cos(40 * M_PI / 180)) *
                        180 / M_PI;
  CHECK(rasr::circular_mean_deg<double>(h4, w4) == Approx(expect).margin(1e-12));
  for (double x : {0.0, 359.999, 180.0, -0.001}) {
    const std::vector<double> one = {x};
    const double m = rasr::circular_mean_deg<double>(one, w3);
    CHECK(m >= 0.0);
    CHECK(m < 360.0);
  }
  const std::vector<double> bad = {0.5, 0.6};
  CHECK_THROWS_WITH(rasr::circular_mean_deg<double>(h, bad), Catch::Contains("sum to"));
  const std::vector<double> neg = {1.5, -0.5};
  CHECK_THROWS_WITH(rasr::circular_mean_deg<double>(h, neg), Catch::Contains("weight 1"));
  CHECK_THROWS_AS(rasr::circular_mean_deg<double>(h, w3), rasr::InvalidArgument);
}

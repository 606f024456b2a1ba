// rasr::CommandIntervals (the regime lookup and its pooling levels), rasr::ArrivalRule and the
// "intervals" entry of lastmeter_config.json.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "rasr/intervals.hpp"
#include "rasr/io/config.hpp"

namespace fs = std::filesystem;

namespace {

rasr::ErrorBounds bounds(double d_lo, double d_hi, double h_lo, double h_hi, std::size_t rows) {
  return {rasr::Interval{d_lo, d_hi}, rasr::Interval{h_lo, h_hi}, rows};
}

}  // namespace

TEST_CASE("intervals: a regime uses its own bounds, else its bucket's, else the global ones") {
  rasr::CommandIntervals in;
  in.global = bounds(-9, 9, -90, 90, 1000);
  in.buckets = {bounds(-2, 3, -20, 20, 300), std::nullopt};
  in.regimes.push_back({0, true, std::size_t{1}, bounds(-1, 1, -10, 12, 80)});
  rasr::BoundsLevel level;
  CHECK(in.lookup(0, true, std::size_t{1}, &level).rows == 80);
  CHECK(level == rasr::BoundsLevel::regime);
  CHECK(in.lookup(0, false, std::size_t{1}, &level).rows == 300);  // other sign: the bucket's
  CHECK(level == rasr::BoundsLevel::bucket);
  CHECK(in.lookup(0, true, std::nullopt, &level).rows == 300);     // unsegmented cell: not that regime
  CHECK(in.lookup(1, true, std::nullopt, &level).rows == 1000);    // bucket without bounds: global
  CHECK(level == rasr::BoundsLevel::global);
  CHECK(in.lookup(5, true, std::nullopt, &level).rows == 1000);
  CHECK(std::string(rasr::bounds_level_name(level)) == "global");

  rasr::Command c;
  c.distance_m = 5.0;
  c.distance_continuous_m = 4.2;
  c.heading_deg = 40.0;
  c.heading_continuous_deg = 37.0;
  in.apply(c, 0, true, std::size_t{1});
  REQUIRE(c.distance_interval_m);
  CHECK(c.distance_interval_m->lo == 4.2 - 1);
  CHECK(c.distance_interval_m->hi == 4.2 + 1);
  CHECK(c.heading_interval_deg->lo == 37.0 - 10);
  CHECK(c.heading_interval_deg->hi == 37.0 + 12);
}

TEST_CASE("arrival rule: ok, the snapped distance within reach, and an interval that holds 0") {
  rasr::ArrivalRule rule;
  rasr::Command c;
  CHECK(rule(c));  // ok, (0, 0), no interval
  c.distance_interval_m = rasr::Interval{0.5, 3.0};
  CHECK_FALSE(rule(c));  // the calibration rules out being there
  c.distance_interval_m = rasr::Interval{-0.5, 3.0};
  CHECK(rule(c));
  c.distance_m = 2.5;
  CHECK_FALSE(rule(c));
  rule.max_distance_m = 2.5;
  CHECK(rule(c));
  c.status = rasr::CommandStatus::degraded;
  CHECK_FALSE(rule(c));
  rule.allow_degraded = true;
  CHECK(rule(c));
  CHECK_FALSE(rule(rasr::Command::failed("bad_image", "x")));
  CHECK_FALSE(rule(rasr::Command::cancelled()));
  CHECK(rule(rasr::Command::same_view()));
  CHECK(rasr::Command::same_view().arrived);
}

TEST_CASE("intervals entry: the release's file has none; bad entries name the key") {
  const auto release = rasr::io::load_calibration_config(rasr::io::release_dir() / "lastmeter_config.json");
  CHECK_FALSE(release.intervals.has_value());
  nlohmann::json j = {{"coverage", 0.9},
                      {"global", {{"distance_m", {-1.0, 2.0}}, {"heading_deg", {-5.0, 5.0}}, {"rows", 40}}},
                      {"regimes", {{{"bucket", 2}, {"sign", "neg"}, {"segment", nullptr},
                                    {"distance_m", {-1.0, 1.0}}, {"heading_deg", {-2.0, 2.0}}, {"rows", 20}}}}};
  const rasr::CommandIntervals in = rasr::io::parse_intervals(j, "cfg.json: /intervals", 7);
  REQUIRE(in.regimes.size() == 1);
  CHECK_FALSE(in.regimes[0].positive);
  CHECK_FALSE(in.regimes[0].segment.has_value());
  j["regimes"][0]["bucket"] = 7;
  CHECK_THROWS_WITH(rasr::io::parse_intervals(j, "cfg.json: /intervals", 7),
                    Catch::Contains("cfg.json: /intervals") && Catch::Contains("bucket"));
  j["regimes"][0]["bucket"] = 2;
  j["global"]["distance_m"] = {2.0, -1.0};
  CHECK_THROWS_WITH(rasr::io::parse_intervals(j, "cfg.json: /intervals", 7), Catch::Contains("lo <= hi"));
  j["global"]["distance_m"] = {-1.0, 2.0};
  j["coverage"] = 1.5;
  CHECK_THROWS_AS(rasr::io::parse_intervals(j, "cfg.json: /intervals", 7), rasr::ConfigError);
}

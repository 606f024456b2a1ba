#include <catch2/catch.hpp>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "rasr/io/config.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";

json released() { return rasr::io::read_json_file(kRelease / "lastmeter_config.json"); }

std::string error_of(const json& j) {
  try {
    rasr::io::parse_calibration_config(j, "cfg.json");
  } catch (const rasr::ConfigError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST_CASE("the released calibration config loads with its shape") {
  const auto config = rasr::io::load_calibration_config(kRelease / "lastmeter_config.json");
  CHECK(config.stacker.gate().name() == "head0");
  CHECK(config.stacker.boundaries().size() == 6);
  CHECK(config.stacker.buckets() == 7);
  CHECK(config.stacker.heads() == 4);
  CHECK(config.regimes.buckets() == 7);
  CHECK(config.head_names == std::vector<std::string>{"distance_head_a", "distance_head_b", "distance_head_c", "distance_head_d"});
  CHECK(config.mode == "bucket_sign_stdseg_snap");
  CHECK(config.regimes.cells()[0][0].segments.has_value());
  CHECK(config.regimes.cells()[0][0].segments->std_cuts.size() == 2);
  CHECK(config.regimes.cells()[6][1].params.scale == 1.004);
  const auto t = rasr::io::load_heading_transform(kRelease / "heading_transform.json");
  CHECK(t.scale == 1.0139999999999996);
  CHECK(t.snap_step == 20.0);
  const auto identity = rasr::io::load_heading_transform(kRelease / "heading_transform_identity.json");
  CHECK(identity.scale == 1.0);
  CHECK_FALSE(identity.snap_step.has_value());
}

TEST_CASE("config round-trips through the released JSON format") {
  const auto config = rasr::io::parse_calibration_config(released(), "released");
  const json again = rasr::io::to_json(config);
  const auto reparsed = rasr::io::parse_calibration_config(again, "again");
  CHECK(reparsed.stacker.weights() == config.stacker.weights());
  CHECK(reparsed.stacker.boundaries() == config.stacker.boundaries());
  CHECK(again["params"] == released()["params"]);
  CHECK(again["segment_params"] == released()["segment_params"]);
  CHECK(again["stacker_candidate"] == released()["stacker_candidate"]);
  CHECK(again["metrics"] == released()["metrics"]);
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_config_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  rasr::io::save_calibration_config(dir / "c.json", config);
  CHECK(rasr::io::read_json_file(dir / "c.json") == again);
  const auto t = rasr::io::load_heading_transform(kRelease / "heading_transform.json");
  rasr::io::save_heading_transform(dir / "h.json", t, json{{"name", "x"}});
  const auto t2 = rasr::io::load_heading_transform(dir / "h.json");
  CHECK(t2.scale == t.scale);
  CHECK(t2.bias == t.bias);
  CHECK(t2.snap_step == t.snap_step);
  CHECK(rasr::io::read_json_file(dir / "h.json")["name"] == "x");
  fs::remove_all(dir);
}

TEST_CASE("config errors name the file and the JSON path") {
  json j = released();
  j.erase("params");
  CHECK_THAT(error_of(j), Catch::Contains("cfg.json") && Catch::Contains("/params: missing key"));

  j = released();
  j["params"]["3"]["neg"].erase("bias");
  CHECK_THAT(error_of(j), Catch::Contains("/params/3/neg/bias: missing key"));

  j = released();
  j["params"]["2"]["pos"]["scale"] = "big";
  CHECK_THAT(error_of(j), Catch::Contains("/params/2/pos/scale: expected a number"));

  j = released();
  j["params"].erase("6");
  CHECK_THAT(error_of(j), Catch::Contains("/params/6: missing key"));

  j = released();
  j["stacker_candidate"]["weights"][3][1] = -0.5;
  CHECK_THAT(error_of(j), Catch::Contains("/stacker_candidate") && Catch::Contains("weights[3][1] must be finite and >= 0"));

  j = released();
  j["stacker_candidate"]["weights"][2][0] = 0.5;
  CHECK_THAT(error_of(j), Catch::Contains("weights[2] sums to"));

  j = released();
  j["stacker_candidate"]["weights"].erase(0);
  CHECK_THAT(error_of(j), Catch::Contains("weights has 6 rows, expected boundaries + 1 = 7"));

  j = released();
  j["stacker_candidate"]["weights"][1] = json::array({0.5, 0.5});
  CHECK_THAT(error_of(j), Catch::Contains("weights[1] has 2 values, expected 4"));

  j = released();
  j["stacker_candidate"]["boundaries"] = json::array({1, 2, 3});
  CHECK_THAT(error_of(j), Catch::Contains("expected boundaries + 1 = 4"));

  j = released();
  j["stacker_candidate"]["boundaries"] = "5,6";
  CHECK_THAT(error_of(j), Catch::Contains("/stacker_candidate/boundaries: expected an array"));

  j = released();
  j["stacker_candidate"]["gate"] = "max";
  CHECK_THAT(error_of(j), Catch::Contains("/stacker_candidate/gate") && Catch::Contains("unknown gate 'max'"));

  j = released();
  j["segment_params"]["4_pos"]["params"].erase(2);
  CHECK_THAT(error_of(j), Catch::Contains("/segment_params/4_pos") && Catch::Contains("std_cuts + 1"));

  j = released();
  j["segment_params"]["1_neg"]["std_cuts"][1] = nullptr;
  CHECK_THAT(error_of(j), Catch::Contains("/segment_params/1_neg/std_cuts/1: expected a number"));

  j = released();
  j["params"]["0"]["pos"]["step"] = 0;
  CHECK_THAT(error_of(j), Catch::Contains("/params/0/pos") && Catch::Contains("step must be finite and > 0"));

  j = released();
  j["head_names"].erase(0);
  CHECK_THAT(error_of(j), Catch::Contains("/head_names: lists 3 heads"));

  CHECK_THAT(error_of(json::array()), Catch::Contains("expected a JSON object"));
}

TEST_CASE("heading transform errors and file errors") {
  CHECK_THROWS_WITH(rasr::io::parse_heading_transform(json{{"scale", "1"}}, "h.json"),
                    Catch::Contains("h.json: /scale: expected a number"));
  CHECK_THROWS_WITH(rasr::io::parse_heading_transform(json{{"snap_step", -20}}, "h.json"),
                    Catch::Contains("h.json") && Catch::Contains("snap_step must be finite and > 0"));
  CHECK_THROWS_WITH(rasr::io::parse_heading_transform(json{{"wrap", 1}}, "h.json"), Catch::Contains("/wrap: expected true or false"));
  CHECK_THROWS_WITH(rasr::io::load_calibration_config("/nonexistent/cfg.json"), Catch::Contains("/nonexistent/cfg.json: cannot open"));
  const fs::path bad = fs::temp_directory_path() / ("rasr_bad_config_" + std::to_string(::getpid()) + ".json");
  std::ofstream(bad) << "{\"params\": [1, 2,";
  CHECK_THROWS_WITH(rasr::io::load_calibration_config(bad), Catch::Contains(bad.filename().string() + ": invalid JSON at byte"));
  fs::remove(bad);
}

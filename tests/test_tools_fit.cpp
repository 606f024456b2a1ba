// End to end through the tools: rasr-synth -> rasr-fit (hold-out) -> rasr-calibrate with the
// fitted files reproduces the fitted calibration on the held-out rows.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rasr/fit/split.hpp"
#include "rasr/fit/table_io.hpp"
#include "rasr/io/config.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

int run(const std::string& command, std::string* output = nullptr) {
  const std::string full = command + " > " + (fs::temp_directory_path() / ("rasr_test_fit_tool_" + std::to_string(::getpid()) + ".log")).string() + " 2>&1";
  const int rc = std::system(full.c_str());
  if (output) {
    std::ifstream in(fs::temp_directory_path() / ("rasr_test_fit_tool_" + std::to_string(::getpid()) + ".log"));
    std::stringstream ss;
    ss << in.rdbuf();
    *output = ss.str();
  }
  return rc;
}

const std::string bin = RASR_BIN_DIR;

}  // namespace

TEST_CASE("rasr-fit writes configs that rasr-calibrate applies unchanged") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_tool_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path csv = dir / "synth.csv";
  REQUIRE(run(bin + "/rasr-synth --out " + csv.string() + " --rows 12000 --scenes 40 --seed 3") == 0);
  std::string log;
  const int rc = run(bin + "/rasr-fit --calib " + csv.string() + " --out " + (dir / "fit").string() +
                         " --holdout-fraction 0.25 --seed 9",
                     &log);
  INFO(log);
  REQUIRE(rc == 0);
  for (const char* f : {"lastmeter_config.json", "heading_transform.json", "report.md", "report.json",
                        "plots/distance_error_by_range.png", "plots/mixture_weights.png", "holdout/labels.csv"}) {
    INFO(f);
    REQUIRE(fs::exists(dir / "fit" / f));
  }
  const auto report = rasr::io::read_json_file(dir / "fit" / "report.json");
  // Table 1's two rows, Table 2's six, six additions, the protocol decoder.
  REQUIRE(report["ablation"]["methods"].size() == 17);
  REQUIRE(report.contains("protocol_decoder"));
  REQUIRE(fs::exists(dir / "fit" / "lastmeter_config_decoder.json"));
  std::ifstream md(dir / "fit" / "report.md");
  std::stringstream mds;
  mds << md.rdbuf();
  REQUIRE(mds.str().find("SYNTHETIC") != std::string::npos);

  const fs::path h = dir / "fit" / "holdout";
  REQUIRE(run(bin + "/rasr-calibrate --heads " + (h / "distance_head_a.csv").string() + " " +
                  (h / "distance_head_b.csv").string() + " " + (h / "distance_head_c.csv").string() + " " +
                  (h / "distance_head_d.csv").string() + " --heading " + (h / "heading_predictions.csv").string() +
                  " --calibration " + (dir / "fit" / "lastmeter_config.json").string() + " --heading-transform " +
                  (dir / "fit" / "heading_transform.json").string() + " --out " + (dir / "calibrated").string(),
              &log) == 0);
  // The same held-out rows through the fitted calibration in-process.
  const auto table = rasr::fit::read_labelled_table(csv);
  const auto split = rasr::fit::split_by_scene(table.scene, 0.25, 9);
  const auto holdout = table.subset(split.second);
  const rasr::Calibration cal =
      rasr::io::load_calibration(dir / "fit" / "lastmeter_config.json", dir / "fit" / "heading_transform.json");
  std::ifstream result(dir / "calibrated" / "result.txt");
  std::string line;
  std::size_t i = 0;
  while (std::getline(result, line)) {
    REQUIRE(i < holdout.rows());
    // Candidates went through %.6f in the exported CSVs, exactly as rasr-fit's own input did.
    const rasr::Command c = cal.command(holdout.row_candidates(i), holdout.heading_pred[i]);
    char expected[64];
    std::snprintf(expected, sizeof expected, "%.6f %.6f", c.heading_deg, c.distance_m);
    REQUIRE(line == expected);
    ++i;
  }
  REQUIRE(i == holdout.rows());
  fs::remove_all(dir);
}

TEST_CASE("rasr-fit reports bad input with the file and column") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_tool_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path csv = dir / "bad.csv";
  std::ofstream(csv) << "scene_id,range_num,heading_num,distance_head_a,heading_pred\ns,1,2,3,4\n";
  std::string log;
  REQUIRE(run(bin + "/rasr-fit --calib " + csv.string() + " --out " + (dir / "o").string(), &log) != 0);
  CHECK(log.find("bad.csv") != std::string::npos);
  CHECK(log.find("distance_head_b") != std::string::npos);
  REQUIRE_FALSE(fs::exists(dir / "o" / "lastmeter_config.json"));
  REQUIRE(run(bin + "/rasr-fit --help", &log) == 0);
  CHECK(log.find("--holdout-fraction") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("rasr-fit --diag fits on one table and scores another; invalid rows are left out and counted") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_tool_diag_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  REQUIRE(run(bin + "/rasr-synth --out " + (dir / "cal.csv").string() + " --rows 8000 --scenes 30 --seed 3") == 0);
  REQUIRE(run(bin + "/rasr-synth --out " + (dir / "d.csv").string() + " --rows 3000 --scenes 12 --seed 5") == 0);
  // The diagnostic table with an is_valid column: every tenth pair failed.
  {
    std::ifstream in(dir / "d.csv");
    std::ofstream out(dir / "diag.csv");
    std::string line;
    std::getline(in, line);
    out << line << ",is_valid\n";
    for (std::size_t i = 0; std::getline(in, line); ++i) out << line << (i % 10 == 0 ? ",False\n" : ",True\n");
  }
  std::string log;
  const int rc = run(bin + "/rasr-fit --calib " + (dir / "cal.csv").string() + " --diag " + (dir / "diag.csv").string() +
                         " --protocol paper --cut-points paper --no-plots --out " + (dir / "fit").string(),
                     &log);
  INFO(log);
  REQUIRE(rc == 0);
  const auto report = rasr::io::read_json_file(dir / "fit" / "report.json");
  CHECK(report["run"]["calibration_rows"] == 8000);
  CHECK(report["run"]["scored_rows"] == 2700);
  CHECK(report["run"]["scored_invalid_excluded"] == 300);
  CHECK(report["ablation"]["rows"] == 2700);
  CHECK(report["ablation"]["invalid_excluded"] == 300);
  CHECK(report["run"]["protocol"]["solver"] == "slsqp");
  CHECK(report["run"]["protocol"]["gate"] == "head0");
  CHECK(report["fit"]["solver"] == "slsqp");
  // The paper fixes the 20-degree heading grid and states six cut points.
  CHECK(report["heading_transform"]["transform"]["snap_step"] == 20.0);
  CHECK(report["heading_transform"]["per_snap_step"].size() == 1);
  CHECK(report["fit"]["boundaries"] == nlohmann::json({5.6, 14.2, 33.7, 53.8, 77.4, 114.8}));
  CHECK(report["run"]["protocol"]["cut_points"] == "explicit (the paper's)");
  CHECK(report["run"]["protocol"]["rasr_choices"].size() >= 8);
  for (const auto& b : report["convex_weights"]) CHECK(b["exact_objective"].is_null());  // no comparison solver
  CHECK(report["ablation"]["methods"][0]["paper"]["row"] == "Raw MASt3R, no calibration");
  std::ifstream md(dir / "fit" / "report.md");
  std::stringstream mds;
  mds << md.rdbuf();
  CHECK(mds.str().find("scored on 2700 rows") != std::string::npos);
  CHECK(mds.str().find("300 invalid rows left out") != std::string::npos);
  CHECK(mds.str().find("protocol `paper`: solver slsqp") != std::string::npos);
  // A diagnostic table and a hold-out at once is refused.
  CHECK(run(bin + "/rasr-fit --calib " + (dir / "cal.csv").string() + " --diag " + (dir / "diag.csv").string() +
                " --holdout-fraction 0.2 --out " + (dir / "x").string(),
            &log) != 0);
  CHECK(log.find("--diag") != std::string::npos);
  // Cut points that are not numbers are refused, naming the flag.
  CHECK(run(bin + "/rasr-fit --calib " + (dir / "cal.csv").string() + " --cut-points 5,x --out " + (dir / "x").string(),
            &log) != 0);
  CHECK(log.find("--cut-points: \"x\" is not a number") != std::string::npos);
  fs::remove_all(dir);
}

// rasr::fit conformal intervals: the order statistics, the pooling rule, the coverage they reach
// on held-out synthetic scenes, and run_fit writing them without changing a command.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numeric>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/fit/conformal.hpp"
#include "rasr/fit/driver.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table_io.hpp"
#include "rasr/io/config.hpp"
#include "synthetic_fixture.hpp"

using namespace rasr::fit;
namespace fs = std::filesystem;

namespace {

LabelledTable synthetic_table(const fs::path& dir, std::size_t rows, std::size_t scenes, std::uint64_t seed) {
  return read_labelled_table(rasr_test::synthetic_csv(dir, rows, scenes, seed));
}

}  // namespace

TEST_CASE("conformal_bounds: the floor((n+1)a/2)-th and ceil((n+1)(1-a/2))-th smallest errors") {
  std::vector<double> e(39);
  std::iota(e.begin(), e.end(), 1.0);     // 1 .. 39
  std::reverse(e.begin(), e.end());       // order does not matter
  const rasr::Interval b = conformal_bounds(e, 0.9);  // ranks floor(2) = 2 and ceil(38) = 38
  CHECK(b.lo == 2.0);
  CHECK(b.hi == 38.0);
  const rasr::Interval b19 = conformal_bounds(std::vector<double>(e.end() - 19, e.end()), 0.9);  // 1..19: ranks 1, 19
  CHECK(b19.lo == 1.0);
  CHECK(b19.hi == 19.0);
  CHECK_THROWS_AS(conformal_bounds(std::vector<double>(18, 1.0), 0.9), rasr::InvalidArgument);  // rank 0
  CHECK_THROWS_AS(conformal_bounds(e, 1.0), rasr::InvalidArgument);
}

TEST_CASE("conformal intervals cover held-out scenes at the nominal rate; small regimes pool upward") {
  const LabelledTable table = synthetic_table(fs::temp_directory_path() / "rasr_test_fit_conformal", 12000, 60, 3);
  const SceneSplit outer = split_by_scene(table.scene, 0.3, 5);
  const LabelledTable fit_rows = table.subset(outer.first), held_out = table.subset(outer.second);
  FitOptions options;
  options.compare_solvers = false;
  options.fit_baselines = false;
  options.fit_decoder = false;
  ConformalOptions conformal;
  conformal.seed = 8;
  const rasr::CommandIntervals intervals = conformal_intervals(fit_rows, options, conformal);
  CHECK(intervals.coverage == 0.9);
  CHECK(intervals.global.rows > 1000);
  CHECK(intervals.global.distance_m.lo < 0.0);
  CHECK(intervals.global.distance_m.hi > 0.0);
  for (const auto& r : intervals.regimes) CHECK(r.bounds.rows >= intervals.min_rows);

  rasr::Calibration cal = fit_calibration(fit_rows, options).calibration();
  cal.set_intervals(intervals);
  const CoverageReport report = measure_coverage(cal, held_out);
  INFO("distance " << report.overall.distance_coverage << ", heading " << report.overall.heading_coverage);
  CHECK(report.overall.rows == held_out.rows());
  CHECK(std::abs(report.overall.distance_coverage - 0.9) < 0.03);
  CHECK(std::abs(report.overall.heading_coverage - 0.9) < 0.03);
  CHECK(report.overall.distance_width > 0.0);
  CHECK(report.levels[0] + report.levels[1] + report.levels[2] == report.overall.rows);

  // Pooling: with a floor above every group, every row uses the global bounds.
  const rasr::Calibration proper = fit_calibration(fit_rows, options).calibration();
  const rasr::CommandIntervals global_only = fit_intervals(proper, fit_rows, 0.9, fit_rows.rows() + 1);
  CHECK(global_only.regimes.empty());
  for (const auto& b : global_only.buckets) CHECK_FALSE(b.has_value());
  rasr::Calibration g = proper;
  g.set_intervals(global_only);
  CHECK(measure_coverage(g, held_out).levels[2] == held_out.rows());

  // The JSON entry round-trips.
  rasr::io::CalibrationConfig config;
  const nlohmann::json j = rasr::io::to_json(intervals);
  const rasr::CommandIntervals back = rasr::io::parse_intervals(j, "test", cal.stacker().buckets());
  CHECK(back.regimes.size() == intervals.regimes.size());
  CHECK(back.global.distance_m.lo == intervals.global.distance_m.lo);
  CHECK(rasr::io::to_json(back) == j);
}

TEST_CASE("run_fit --coverage: the intervals go into the config, the coverage into the report, commands unchanged") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_fit_conformal_run";
  synthetic_table(dir, 6000, 30, 4);
  FitRun run;
  run.calib = dir / "synth.csv";
  run.out = dir / "fit";
  run.plots = false;
  run.export_holdout = false;
  run.options.compare_solvers = false;
  run.holdout_fraction = 0.3;
  run.seed = 2;
  const nlohmann::json summary = run_fit(run);
  CHECK(summary["interval_coverage"]["nominal"] == 0.9);
  const auto report = rasr::io::read_json_file(dir / "fit" / "report.json");
  REQUIRE(report.contains("intervals"));
  CHECK(report["intervals"]["overall"]["distance_coverage"].get<double>() > 0.8);
  CHECK(report["intervals"]["buckets"].size() == 7);
  std::ifstream md(dir / "fit" / "report.md");
  const std::string text{std::istreambuf_iterator<char>(md), std::istreambuf_iterator<char>()};
  CHECK(text.find("## Calibrated intervals (split conformal)") != std::string::npos);

  FitRun plain = run;
  plain.out = dir / "plain";
  plain.conformal.coverage = 0;
  run_fit(plain);
  const auto with = rasr::io::load_calibration(dir / "fit" / "lastmeter_config.json", dir / "fit" / "heading_transform.json");
  const auto without = rasr::io::load_calibration(dir / "plain" / "lastmeter_config.json", dir / "plain" / "heading_transform.json");
  REQUIRE(with.intervals().has_value());
  CHECK_FALSE(without.intervals().has_value());
  const LabelledTable table = read_labelled_table(run.calib);
  for (std::size_t i = 0; i < table.rows(); i += 7) {
    const rasr::Command a = with.command(table.row_candidates(i), table.heading_pred[i]);
    const rasr::Command b = without.command(table.row_candidates(i), table.heading_pred[i]);
    REQUIRE(a.distance_m == b.distance_m);
    REQUIRE(a.heading_deg == b.heading_deg);
    REQUIRE(a.distance_interval_m.has_value());
    REQUIRE(a.heading_interval_deg.has_value());
    CHECK_FALSE(b.distance_interval_m.has_value());
  }
}

TEST_CASE("run_fit: a table with one scene is fitted without intervals, and the log says why") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_fit_conformal_one_scene";
  synthetic_table(dir, 3000, 1, 6);
  FitRun run;
  run.calib = dir / "synth.csv";
  run.out = dir / "fit";
  run.plots = false;
  run.options.compare_solvers = false;
  std::vector<std::string> warnings;
  run.log = [&](rasr::LogLevel level, std::string_view line) {
    if (level == rasr::LogLevel::warning) warnings.emplace_back(line);
  };
  run_fit(run);
  const auto config = rasr::io::load_calibration_config(dir / "fit" / "lastmeter_config.json");
  CHECK_FALSE(config.intervals.has_value());
  REQUIRE(warnings.size() == 1);
  CHECK_THAT(warnings[0], Catch::Contains("no calibrated intervals") && Catch::Contains("two scenes"));
}

// rasr::fit::run_fit, the driver under rasr-fit: its files against the steps it chains, run
// in-process (read, scene split, fit_calibration, evaluate_ablation).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "log_capture.hpp"
#include "rasr/fit/driver.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table_io.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "synthetic_fixture.hpp"

using namespace rasr::fit;
namespace fs = std::filesystem;

namespace {

// A fresh folder with a rasr-synth table, and a run on it (no plots, one solver: lean).
FitRun synthetic_run(const std::string& name, std::size_t rows, std::size_t scenes, std::uint64_t seed) {
  const fs::path dir = fs::temp_directory_path() / name;
  FitRun run;
  run.calib = rasr_test::synthetic_csv(dir, rows, scenes, seed);
  run.out = dir / "fit";
  run.plots = false;
  run.options.compare_solvers = false;
  return run;
}

}  // namespace

TEST_CASE("run_fit writes what the chained steps give, and the held-out rows as calibrate inputs") {
  FitRun run = synthetic_run("rasr_test_fit_driver", 6000, 30, 11);
  const fs::path dir = run.out.parent_path();
  run.holdout_fraction = 0.25;
  run.seed = 9;
  const nlohmann::json summary = run_fit(run);

  // The same steps, in-process.
  const LabelledTable table = read_labelled_table(run.calib);
  const SceneSplit split = split_by_scene(table.scene, 0.25, 9);
  const LabelledTable fit_rows = table.subset(split.first), holdout = table.subset(split.second);
  const FitResult direct = fit_calibration(fit_rows, run.options);
  const Ablation ablation = evaluate_ablation(direct, holdout);

  CHECK(summary["fit_rows"] == fit_rows.rows());
  CHECK(summary["holdout_distance_rel_error"]["full_rasr"].get<double>() ==
        Approx(ablation.at("full_rasr").metrics.distance_rel_error).margin(1e-12));
  CHECK_FALSE(summary.contains("plots"));
  CHECK_FALSE(fs::exists(dir / "fit" / "plots"));

  // The written config is the in-process fit: the same command for every held-out row.
  const rasr::Calibration written =
      rasr::io::load_calibration(dir / "fit" / "lastmeter_config.json", dir / "fit" / "heading_transform.json");
  const rasr::Calibration expected = direct.calibration();
  for (std::size_t i = 0; i < holdout.rows(); ++i) {
    const auto a = written.command(holdout.row_candidates(i), holdout.heading_pred[i]);
    const auto b = expected.command(holdout.row_candidates(i), holdout.heading_pred[i]);
    REQUIRE(a.distance_m == Approx(b.distance_m).margin(1e-9));
    REQUIRE(a.heading_deg == Approx(b.heading_deg).margin(1e-9));
  }

  // rasr-synth scene names mark the report synthetic without being asked.
  std::ifstream md(dir / "fit" / "report.md");
  CHECK(std::string(std::istreambuf_iterator<char>(md), std::istreambuf_iterator<char>()).find("SYNTHETIC") !=
        std::string::npos);

  // holdout/: every held-out row, in order, named by scene, values through %.6f.
  REQUIRE(summary["holdout"]["heads"].size() == 4);
  for (std::size_t m = 0; m < 4; ++m) {
    rasr::io::CsvReader csv(summary["holdout"]["heads"][m].get<std::string>());
    CHECK(csv.header() == std::vector<std::string>{"manifest_index", "scene_id", "pair_id", "range_pred"});
    std::size_t i = 0;
    for (; csv.next(); ++i) {
      REQUIRE(i < holdout.rows());
      CHECK(std::string(csv.field(1)) == holdout.scene_names[holdout.scene[i]]);
      CHECK(std::string(csv.field(2)) == "p" + std::to_string(i));
      REQUIRE(csv.number(3) == Approx(holdout.candidate(i, m)).margin(5.000001e-7));
    }
    CHECK(i == holdout.rows());
  }
  rasr::io::CsvReader labels(dir / "fit" / "holdout" / "labels.csv");
  for (std::size_t i = 0; labels.next(); ++i) {
    REQUIRE(labels.number(*labels.column("range_num")) == holdout.range[i]);
    REQUIRE(labels.number(*labels.column("heading_num")) == holdout.heading[i]);
  }
  rasr::io::CsvReader heading(dir / "fit" / "holdout" / "heading_predictions.csv");
  for (std::size_t i = 0; heading.next(); ++i) {
    REQUIRE(heading.number(3) == Approx(holdout.heading_pred[i]).margin(5.000001e-7));
  }
}

TEST_CASE("run_fit without a hold-out fits every row and exports nothing") {
  const FitRun run = synthetic_run("rasr_test_fit_driver_all", 3000, 10, 2026);
  const fs::path dir = run.out.parent_path();
  const auto summary = run_fit(run);
  CHECK(summary["fit_rows"] == 3000);
  CHECK_FALSE(summary.contains("holdout"));
  CHECK_FALSE(summary.contains("holdout_distance_rel_error"));
  CHECK_FALSE(fs::exists(dir / "fit" / "holdout"));
  CHECK(fs::exists(summary["config"].get<std::string>()));
  CHECK(fs::exists(summary["report_json"].get<std::string>()));
}

TEST_CASE("run_fit and the table writers send their progress to the given log sink, nothing to stderr") {
  FitRun run = synthetic_run("rasr_test_fit_driver_log", 2000, 10, 5);
  const fs::path dir = run.out.parent_path();
  rasr_test::LogCapture log;
  run.log = log.sink();
  log.run([&] {
    SyntheticConfig synth;
    synth.rows = 500;
    write_synthetic_csv(dir / "again.csv", SyntheticGenerator(synth), log.sink());
    run_fit(run);
  });
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "writing again.csv: "));
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "reading synth.csv: "));
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "rasr-fit: fitting on 2000 rows"));
  CHECK(log.defaults.empty());
  CHECK(log.stderr_text.empty());
  fs::remove_all(dir);
}

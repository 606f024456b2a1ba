// rasr-bench-fit: times the calibration fit (no head training) on a synthetic table of the
// paper's calibration-set size, stage by stage.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <iostream>

#include "cli/tool.hpp"
#include "rasr/clock.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table_io.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-bench-fit: time rasr::fit::fit_calibration on SYNTHETIC calibration rows (default: the\n"
      "paper's calibration-set size, 367,416 rows) or on --calib FILE. Prints JSON with the total\n"
      "and per-stage seconds (cut points, convex weights, regime calibrator, heading transform,\n"
      "ablation baselines).\n\n"
      "Example:\n  rasr-bench-fit --rows 367416 --solver exact --repeat 3\n"};
  rasr::fit::SyntheticConfig config;
  config.rows = 367416;
  config.scenes = 600;
  std::string solver = "exact", calib;
  int repeat = 1;
  bool no_compare = false, no_baselines = false;
  app.add_option("--rows", config.rows, "synthetic rows")->capture_default_str();
  app.add_option("--scenes", config.scenes, "synthetic scenes")->capture_default_str();
  app.add_option("--seed", config.seed, "synthetic seed")->capture_default_str();
  app.add_option("--calib", calib, "time the fit on this calibration CSV instead (load time reported)")
      ->check(CLI::ExistingFile);
  app.add_option("--solver", solver, "exact or slsqp")->check(CLI::IsMember({"exact", "slsqp"}))->capture_default_str();
  app.add_flag("--no-compare", no_compare, "run only the chosen weight solver");
  app.add_flag("--no-baselines", no_baselines, "skip the ablation baselines stage");
  app.add_option("--repeat", repeat, "repetitions (each reported)")->capture_default_str();
  if (auto rc = rasr::cli::parse(app, "rasr-bench-fit", argc, argv)) return *rc;
  try {
    const auto t0 = rasr::Clock::now();
    const rasr::fit::LabelledTable table =
        calib.empty() ? rasr::fit::SyntheticGenerator(config).table() : rasr::fit::read_labelled_table(calib);
    const double prepare = rasr::seconds_since(t0);
    rasr::fit::FitOptions options;
    options.solver = rasr::fit::parse_weight_solver(solver);
    options.compare_solvers = !no_compare;
    options.fit_baselines = !no_baselines;
    nlohmann::json runs = nlohmann::json::array();
    for (int r = 0; r < repeat; ++r) {
      const auto fit = rasr::fit::fit_calibration(table, options);
      nlohmann::json stages = nlohmann::json::object(), cpu = nlohmann::json::object();
      for (const auto& t : fit.timings) {
        stages[t.stage] = t.seconds;
        cpu[t.stage] = t.cpu_seconds;
      }
      runs.push_back({{"total_seconds", fit.total_seconds()},
                      {"total_cpu_seconds", fit.total_cpu_seconds()},
                      {"stages_seconds", stages},
                      {"stages_cpu_seconds", cpu}});
      std::cerr << fmt::format("run {}: {:.2f} s wall, {:.2f} s CPU\n", r + 1, fit.total_seconds(),
                               fit.total_cpu_seconds());
    }
    const nlohmann::json out = {{"rows", table.rows()},
                                {"source", calib.empty() ? "synthetic (rasr-synth generator)" : calib},
                                {calib.empty() ? "generate_seconds" : "load_seconds", prepare},
                                {"solver", solver},
                                {"compare_solvers", !no_compare},
                                {"runs", runs}};
    std::cout << out.dump(2) << "\n";
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-fit: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

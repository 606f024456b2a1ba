// rasr-eval: score a PairUAV result.txt against ground truth.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <iostream>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/io/output_file.hpp"
#include "rasr/batch/evaluation.hpp"
#include "rasr/io/result_txt.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-eval: score a result.txt (\"heading distance\" per line) against PairUAV ground truth.\n\n"
      "Metrics over N pairs, with predictions (h^, d^) and labels (h, d):\n"
      "  distance_rel_error = mean |d^ - d| / max(|d|, distance_floor)\n"
      "  angle_rel_error    = mean |wrap180(h^ - h)| / max(|h|, angle_floor)\n"
      "  final_score        = (distance_rel_error + angle_rel_error) / 2\n"
      "plus distance_mae_m and heading_mae_deg. Both floors default to 0.5 (the challenge's).\n\n"
      "Ground truth: a PairUAV JSON directory (<dir>/<scene>/<pair>.json with heading_num and\n"
      "range_num, taken in the challenge's order) or a CSV with heading_num and range_num columns.\n\n"
      "Example:\n  rasr-eval --result out/result.txt --truth data/PairUAV/test\n"};
  std::string result, truth, out;
  rasr::MetricsOptions options;
  app.add_option("--result", result, "result.txt to score")->required()->check(CLI::ExistingFile);
  app.add_option("--truth", truth, "ground truth: JSON directory or CSV")->required()->check(CLI::ExistingPath);
  app.add_option("--distance-floor", options.distance_floor, "denominator floor for distances, metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--angle-floor", options.angle_floor, "denominator floor for headings, degrees")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--out", out, "also write the JSON report to this file");
  if (auto rc = rasr::cli::parse(app, "rasr-eval", argc, argv)) return *rc;
  return rasr::cli::guarded("rasr-eval", [&] {
    const auto predictions = rasr::io::load_result_txt(result);
    const auto labels = rasr::batch::load_ground_truth(truth);
    const rasr::Metrics m = rasr::batch::evaluate(predictions, labels, options);
    const std::string json = rasr::batch::metrics_json(m, options);
    std::cout << json;
    if (!out.empty()) rasr::io::write_file(out, json);
    return 0;
  });
}

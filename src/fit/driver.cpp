#include "rasr/io/progress.hpp"
#include "rasr/fit/driver.hpp"

#include <fmt/format.h>

#include <chrono>
#include <ctime>
#include <functional>
#include <iostream>
#include <optional>

#include "rasr/fit/split.hpp"
#include "rasr/fit/table_io.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/output_file.hpp"

namespace rasr::fit {
namespace fs = std::filesystem;
using nlohmann::json;

json export_holdout(const fs::path& dir, const LabelledTable& t) {
  using Line = io::CsvLine<std::string>;
  auto write = [&](const std::string& name, std::vector<std::string> columns,
                   const std::function<void(std::size_t, Line&)>& cells) {
    io::CsvFile f(dir / name);
    columns.insert(columns.begin(), {"manifest_index", "scene_id", "pair_id"});
    std::string buf = io::csv_header(columns, io::LineEnd::lf);
    for (std::size_t i = 0; i < t.rows(); ++i) {
      Line line(buf, io::LineEnd::lf);
      line.integer(static_cast<long long>(i)).text(t.scene_names[t.scene[i]]).raw("p" + std::to_string(i));
      cells(i, line);
      line.end();
      f.write_if_large(buf);
    }
    f.write_all(buf);
    f.commit();
    return (dir / name).string();
  };
  json files = json::object();
  json heads = json::array();
  for (std::size_t m = 0; m < t.heads; ++m) {
    heads.push_back(write(t.head_names[m] + ".csv", {"range_pred"},
                          [&](std::size_t i, Line& line) { line.fixed(t.candidate(i, m), 6); }));
  }
  files["heads"] = heads;
  files["heading"] = write("heading_predictions.csv", {"heading_pred"},
                           [&](std::size_t i, Line& line) { line.fixed(t.heading_pred[i], 6); });
  files["labels"] = write("labels.csv", {"range_num", "heading_num"},
                          [&](std::size_t i, Line& line) { line.shortest(t.range[i]).shortest(t.heading[i]); });
  return files;
}

namespace {

// The distance-binned comparison of full RASR with global stacking: its plot, and its rows for
// the report.
json distance_bins_report(const fs::path& out, const LabelledTable& holdout, const Ablation& ablation) {
  const auto bins = compare_by_distance(holdout, ablation.at("full_rasr").distance,
                                        ablation.at("global_convex_stacking").distance);
  plot_distance_bins(out / "plots" / "distance_error_by_range.png", bins, "full RASR", "global convex stacking");
  json rows = json::array();
  for (std::size_t j = 0; j < bins.counts.size(); ++j) {
    rows.push_back({{"from", bins.edges[j]}, {"to", bins.edges[j + 1]}, {"rows", bins.counts[j]},
                    {"full_rasr", bins.method_error[j]}, {"global_convex_stacking", bins.baseline_error[j]},
                    {"relative_reduction", bins.reduction[j]}});
  }
  return rows;
}

}  // namespace

json run_fit(const FitRun& r) {
  const auto t0 = Clock::now();
  const std::clock_t c0 = std::clock();
  const LabelledTable table = read_labelled_table(r.calib, default_head_names(), r.log);
  const bool has_diag = !r.diag.empty();
  if (has_diag && r.holdout_fraction > 0) {
    throw InvalidArgument("rasr-fit: --diagnostic-table scores a separate table; a --holdout-fraction as well would score neither");
  }
  FitOptions options = r.options;
  apply_protocol(options, r.protocol);
  const double load_seconds = seconds_since(t0);
  const double load_cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  const bool synthetic =
      r.synthetic || (!table.scene_names.empty() && table.scene_names[0].rfind("synthetic_scene_", 0) == 0);

  LabelledTable fit_rows, holdout_rows;
  const bool has_holdout = r.holdout_fraction > 0 || has_diag;
  if (has_diag) {
    fit_rows = table;
    holdout_rows = read_labelled_table(r.diag, table.head_names, r.log);
  } else if (has_holdout) {
    const auto split = split_by_scene(table.scene, r.holdout_fraction, r.seed);
    fit_rows = table.subset(split.first);
    holdout_rows = table.subset(split.second);
  } else {
    fit_rows = table;
  }
  io::log(r.log, LogLevel::info,
          fmt::format("rasr-fit: fitting on {} rows{}", fit_rows.rows(),
                      has_holdout ? fmt::format(", scoring {} {} rows", holdout_rows.rows(),
                                                has_diag ? "diagnostic" : "held-out")
                                  : ""));
  FitResult fit = fit_calibration(fit_rows, options);
  fit.timings.insert(fit.timings.begin(), {"load_csv", load_seconds, load_cpu});
  if (r.conformal.coverage > 0) {
    const auto c0 = Clock::now();
    const std::clock_t cpu0 = std::clock();
    ConformalOptions conformal = r.conformal;
    conformal.seed = r.seed + 1;
    io::log(r.log, LogLevel::info, fmt::format("rasr-fit: conformal intervals at coverage {}", conformal.coverage));
    try {
      fit.config.intervals = conformal_intervals(fit_rows, options, conformal);
    } catch (const InvalidArgument& e) {
      // Too few scenes or rows for a conformal split: the fit stands, without intervals.
      io::log(r.log, LogLevel::warning, fmt::format("rasr-fit: no calibrated intervals: {}", e.what()));
    }
    fit.timings.push_back({"conformal_intervals", seconds_since(c0),
                           static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC});
  }

  json summary = json::object();
  json run = {{"calib", r.calib.string()},
              {"solver", solver_name(options.solver)},
              {"protocol", protocol_json(options, r.protocol)},
              {"calibration_rows", fit_rows.rows()},
              {"calibration_invalid_excluded", table.invalid_excluded},
              {"scored_set", has_diag ? "diagnostic table (--diagnostic-table)" : has_holdout ? "held-out scenes of --calibration-table" : "none"},
              {"holdout_fraction", r.holdout_fraction},
              {"seed", r.seed},
              {"synthetic", synthetic},
              {"input_rows", table.rows()},
              {"input_scenes", table.scene_names.size()}};
  save_fitted_config(r.out, fit, run);
  summary["config"] = (r.out / "lastmeter_config.json").string();
  summary["heading_transform"] = (r.out / "heading_transform.json").string();

  std::optional<Ablation> ablation;
  if (has_diag) run["diag"] = r.diag.string();
  if (has_holdout) {
    run["scored_rows"] = holdout_rows.rows();
    run["scored_invalid_excluded"] = holdout_rows.invalid_excluded;
    ablation = evaluate_ablation(fit, holdout_rows);
    if (r.plots) run["distance_bins"] = distance_bins_report(r.out, holdout_rows, *ablation);
    if (r.export_holdout) summary["holdout"] = export_holdout(r.out / "holdout", holdout_rows);
  }
  if (r.plots) {
    plot_weight_heatmap(r.out / "plots" / "mixture_weights.png", fit.config.stacker, fit.config.head_names);
    run["plots"] = has_holdout ? json::array({"plots/distance_error_by_range.png", "plots/mixture_weights.png"})
                               : json::array({"plots/mixture_weights.png"});
  }
  const Ablation* scored = ablation ? &*ablation : nullptr;
  json report = report_json(fit, scored, run);
  std::string markdown = report_markdown(fit, scored, run);
  if (fit.config.intervals && has_holdout) {
    const CoverageReport coverage = measure_coverage(fit.calibration(), holdout_rows);
    report["intervals"] = to_json(coverage, *fit.config.intervals);
    markdown += coverage_markdown(coverage, *fit.config.intervals,
                                  has_diag ? "diagnostic table (--diag)" : "held-out scenes of --calib");
    summary["interval_coverage"] = {{"nominal", coverage.nominal},
                                    {"distance", coverage.overall.distance_coverage},
                                    {"heading", coverage.overall.heading_coverage}};
  }
  io::write_json_file(r.out / "report.json", report);
  io::write_file(r.out / "report.md", markdown);
  summary["report_md"] = (r.out / "report.md").string();
  summary["report_json"] = (r.out / "report.json").string();
  if (r.plots) summary["plots"] = (r.out / "plots").string();
  summary["fit_rows"] = fit.rows;
  summary["timings_seconds"] = report["timings_seconds"];
  summary["cpu_seconds"] = report["cpu_seconds"];
  if (ablation) {
    json methods = json::object();
    for (const auto& m : ablation->methods) methods[m.key] = m.metrics.distance_rel_error;
    summary["holdout_distance_rel_error"] = methods;
  }
  return summary;
}

}  // namespace rasr::fit

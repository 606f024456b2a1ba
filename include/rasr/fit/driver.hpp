#pragma once
// The whole rasr-fit run as one call: read the labelled table, hold out a seeded share of its
// scenes, fit, and write the configs, the report, the plots and the held-out rows as
// rasr-calibrate inputs. Compiled in rasr::fit (src/fit/driver.cpp).
#include <cstdint>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "rasr/fit/conformal.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/fit/table.hpp"
#include "rasr/log.hpp"

namespace rasr::fit {

struct FitRun {
  std::filesystem::path calib;  // labelled calibration CSV (rasr/fit/table_io.hpp's layout)
  // A separate diagnostic table (the paper's scene-disjoint 14,856 pairs): fit on all of calib,
  // score the ablation on it. Empty: the seeded scene hold-out of calib (holdout_fraction).
  std::filesystem::path diag;
  std::string protocol = "rasr";  // apply_protocol: "paper" or "rasr"
  std::filesystem::path out;    // output folder
  FitOptions options;
  double holdout_fraction = 0;  // share of scenes held out for the ablation (0: none)
  std::uint64_t seed = 0;       // of the scene split
  bool synthetic = false;       // label the report synthetic (automatic for rasr-synth scenes)
  bool plots = true;            // plots/*.png
  bool export_holdout = true;   // holdout/ (with a hold-out)
  LogSink log;                  // stage lines and progress; empty: rasr::io::log_sink()
  // Calibrated intervals (rasr/fit/conformal.hpp): written into lastmeter_config.json's
  // "intervals" and their coverage measured on the scored rows; coverage 0: none. The scene
  // split of the conformal rows uses seed + 1.
  ConformalOptions conformal;
};

// Writes OUT/lastmeter_config.json, heading_transform.json, report.json, report.md, plots/ and
// holdout/; returns the summary rasr-fit prints (paths, fit rows, timings and, with a hold-out
// or a diagnostic table, each method's relative distance error on it). Invalid rows of either
// table are left out and counted; the report states both sets' row counts. Progress to run.log.
nlohmann::json run_fit(const FitRun& run);

// The rows of `t` in rasr-calibrate's input layout: one <head name>.csv (range_pred) per head
// and heading_predictions.csv (heading_pred), both %.6f, plus labels.csv (range_num,
// heading_num); pair i is named p<i>. Returns {"heads": [...], "heading": ..., "labels": ...}.
nlohmann::json export_holdout(const std::filesystem::path& dir, const LabelledTable& t);

}  // namespace rasr::fit

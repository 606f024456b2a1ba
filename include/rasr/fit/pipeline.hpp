#pragma once
// The whole calibration procedure: from a labelled calibration table to the released
// configuration files (stacker cut points and convex weights, regime calibrator, heading
// transform), plus the ablation baselines and their scores on held-out scenes.
// Compiled in rasr::fit (src/fit/pipeline.cpp).
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/fit/baseline.hpp"
#include "rasr/fit/convex_weights.hpp"
#include "rasr/fit/heading_fit.hpp"
#include "rasr/fit/regime_fit.hpp"
#include "rasr/fit/table.hpp"
#include "rasr/io/config.hpp"

namespace rasr::fit {

struct FitOptions {
  WeightSolver solver = WeightSolver::exact;
  bool compare_solvers = true;        // also run the other solver and report both objectives
  Gate gate = Gate::parse("head0");
  std::size_t buckets = 7;            // used when `boundaries` is empty: quantile cut points
  std::vector<double> boundaries;     // explicit stacker boundaries (strictly increasing)
  std::size_t min_bucket_rows = 100;  // below: the bucket takes the global weights
  int slsqp_max_evaluations = 300;
  RegimeFitOptions regimes;
  HeadingFitOptions heading;
  bool fit_baselines = true;          // the ablation's comparison methods
  bool parallel = true;               // fit the heading transform on a second thread
  // The optional protocol decoder (rasr/decoder.hpp), fitted on at most this many calibration
  // rows taken at an even stride (its grid search decodes every row for every weight).
  bool fit_decoder = true;
  std::size_t decoder_max_rows = 20000;
};

struct BucketWeights {
  std::size_t bucket = 0;
  std::size_t rows = 0;
  std::vector<double> weights;        // the weights written to the config
  double slsqp_objective = -1;        // -1 when that solver did not run
  double exact_objective = -1;
  int slsqp_evaluations = 0;
  int exact_iterations = 0;
  bool fallback = false;              // took the global weights (too few rows)
};

struct StageTiming {
  std::string stage;
  double seconds = 0;      // wall clock
  double cpu_seconds = 0;  // CPU time of the thread that ran it: the honest number on a loaded machine
  bool concurrent = false; // ran beside the other stages (its wall time is not added to the total)
};

// Methods the ablation compares, all fitted on the calibration rows.
struct Baselines {
  std::size_t best_head = 0;          // lowest raw calibration distance error
  LinearMap global_affine;            // on the best head, unsnapped
  AffineSnap<double> global_snapped;  // on the best head, snapped to the grid
  std::vector<double> global_weights; // one convex mixture for all rows
  AffineSnap<double> stacked_snapped; // one snapped affine on the bucketed stack r
};

struct FitResult {
  io::CalibrationConfig config;
  HeadingTransform<double> heading;
  HeadingFit heading_fit;
  std::vector<BucketWeights> bucket_weights;
  BucketWeights global_weights;       // the all-rows fit (fallback and ablation)
  std::vector<RegimeFitEntry> regime_entries;
  Baselines baselines;
  std::optional<DecoderFit> decoder_fit;  // when options.fit_decoder
  std::vector<StageTiming> timings;
  std::size_t rows = 0;
  std::size_t scenes = 0;

  // The fitted calibration with the released grid snaps (the config as written).
  Calibration calibration() const {
    return Calibration(config.stacker, config.regimes, heading, config.head_names);
  }
  // The same with the fitted protocol decoder selected (requires decoder_fit).
  Calibration decoded_calibration() const;
  double total_seconds() const;
  double total_cpu_seconds() const;
};

FitResult fit_calibration(const LabelledTable& calibration_rows, const FitOptions& options = {});

// One ablation method's outputs and scores on a table. The rows of Table 2 of the RASR paper
// come first, named and defined as there (paper_row); rasr's own rows follow, marked as
// additions. Table 2's rows:
//   best_single_head          Best single head (calibrated): the best head (lowest distance
//                             error on the fitting rows) with the protocol-specific calibration
//                             fitted on it alone (one affine, snapped to the 2.5 m grid), heading
//                             transform.
//   global_scale_calibration  Global scale calibration, without the protocol-specific
//                             calibration: one unsnapped affine map of the best head; the heading
//                             transform still applies.
//   bucketed_stacking         Bucketed convex stacking, without the protocol-specific
//                             calibration: the range-aware mixture r, unsnapped; heading transform.
//   raw_heading_predictor     Full RASR's distance with the raw heading predictor phi (no heading
//                             transform).
//   full_rasr                 Full RASR: bucketed stacking, regime calibrator (bucket x sign x
//                             spread, snapped), heading transform.
// Additions: uncalibrated_best_head (raw candidate, raw heading), global_convex_stacking (one
// mixture for all ranges, heading transform), bucketed_stacking_global_snap (r with one snapped
// affine, heading transform) and full_rasr_protocol_decoder (when the decoder was fitted).
struct AblationRow {
  std::string key;          // "full_rasr", "best_single_head", ...
  std::string name;         // as in Table 2, or the addition's name
  std::string description;  // what the distance and the heading are
  bool paper_row = false;   // a row of the paper's Table 2 (else a rasr addition)
  Metrics metrics;
  std::vector<double> distance;  // per-row outputs (kept for the plots)
  std::vector<double> heading;
};

struct Ablation {
  std::size_t rows = 0;
  std::size_t scenes = 0;
  std::vector<AblationRow> methods;
  const AblationRow& at(const std::string& key) const;
};

// Scores every method of the ablation (needs options.fit_baselines) on `table`.
Ablation evaluate_ablation(const FitResult& fit, const LabelledTable& table);

// The calibration's outputs on a table (distance, heading per row).
void apply_calibration(const Calibration& calibration, const LabelledTable& table, std::vector<double>& distance,
                       std::vector<double>& heading);

// Report files. JSON: fit summary, per-bucket weights and both solver objectives, regimes,
// heading transform, timings and the ablation. Markdown: the same as tables.
nlohmann::json report_json(const FitResult& fit, const Ablation* ablation, const nlohmann::json& run_info);
std::string report_markdown(const FitResult& fit, const Ablation* ablation, const nlohmann::json& run_info);
// Parts of report.md: the stacker's gate, cut points and solver (with the paper's SLSQP note), and
// the ablation table with each row's definition (Table 2 rows first, additions marked).
std::string stacker_summary(const FitResult& fit, const std::string& solver);
std::string ablation_markdown(const Ablation& ablation);

// Writes lastmeter_config.json and heading_transform.json (released format) into `dir`.
void save_fitted_config(const std::filesystem::path& dir, const FitResult& fit, const nlohmann::json& provenance);

// Relative distance error per true-|distance| bin of two methods (for the plot and report).
struct BinComparison {
  std::vector<double> edges;           // bins [edges[j], edges[j+1])
  std::vector<std::size_t> counts;
  std::vector<double> method_error;    // full RASR
  std::vector<double> baseline_error;  // global convex stacking
  std::vector<double> reduction;       // 1 - method / baseline
};
BinComparison compare_by_distance(const LabelledTable& table, const std::vector<double>& method,
                                  const std::vector<double>& baseline, std::vector<double> edges = {});

// PNG plots drawn with OpenCV (src/fit/plots.cpp).
void plot_distance_bins(const std::filesystem::path& png, const BinComparison& bins, const std::string& method_label,
                        const std::string& baseline_label);
void plot_weight_heatmap(const std::filesystem::path& png, const ConvexStacker<double>& stacker,
                         const std::vector<std::string>& head_names);

}  // namespace rasr::fit

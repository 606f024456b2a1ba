#pragma once
// The whole calibration procedure: from a labelled calibration table to the released
// configuration files (stacker cut points and convex weights, regime calibrator, heading
// transform), plus the ablation baselines and their scores on held-out scenes.
// Compiled in rasr::fit (src/fit/pipeline.cpp).
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>

#include "rasr/calibrator.hpp"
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
  double slsqp_ftol_abs = 0;          // 0: rasr's tight tolerances; the paper preset: scipy's 1e-6
  // Fit the convex weights on s0 * candidates, s0 the best pure scale of the candidates' mean
  // (best_pure_scale), so heads of any common scale get the same weights; the stored weights
  // stay convex and r stays on the candidates' scale (the regime calibrator maps it). Off (the
  // paper preset): the relative error of r itself, as the paper states it.
  bool normalise_candidate_scale = true;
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

// Methods the ablation compares, all fitted on the calibration rows. "Regimes fitted on an
// estimate" is the protocol-specific calibration (bucket of the range proxy x sign x spread
// segment, snapped affine rules) fitted with that estimate in place of the stacked r. Every
// affine here is fitted without bounds (fit_global_affine, fit_affine_snap), so each follows
// its estimate's scale.
struct Baselines {
  // Best single head: the lowest calibration error after one unsnapped global affine of the
  // head (a choice that does not depend on the heads' common scale).
  std::size_t best_head = 0;
  std::vector<double> global_weights; // one convex mixture g for all rows (the stacker's objective)
  LinearMap global_affine;            // Table 2's global rows: one unsnapped affine of g
  std::optional<RegimeCalibrator<double>> global_regimes;     // fitted on global_affine(g)
  // The best head replacing the pool: its own gate (cut points of |best head|, or the explicit
  // boundaries), its candidate as the stacked value, one spread segment.
  std::vector<double> best_head_boundaries;
  std::optional<RegimeCalibrator<double>> best_head_regimes;
  LinearMap best_head_affine;         // rasr additions: one affine of the best head ...
  std::optional<RegimeCalibrator<double>> best_head_affine_regimes;  // ... and regimes on it
  AffineSnap<double> best_head_snapped;  // one snapped affine of the best head
  AffineSnap<double> stacked_snapped; // one snapped affine on the bucketed stack r
  // With a distance_geo column (rasr additions): one affine of the geometric distance, and
  // regimes fitted on it.
  std::optional<LinearMap> geo_affine;
  std::optional<RegimeCalibrator<double>> geo_regimes;
};

struct FitResult {
  io::CalibrationConfig config;
  HeadingTransform<double> heading;
  HeadingFit heading_fit;
  std::vector<BucketWeights> bucket_weights;
  BucketWeights global_weights;       // the all-rows fit (fallback and ablation)
  double candidate_scale = 1;         // s0 the weights were fitted at (1: not normalised)
  std::vector<RegimeFitEntry> regime_entries;
  Baselines baselines;
  std::optional<DecoderFit> decoder_fit;  // when options.fit_decoder
  std::vector<StageTiming> timings;
  std::size_t rows = 0;
  std::size_t scenes = 0;

  // The fitted calibration with the released grid snaps (the config as written, with its
  // intervals when rasr/fit/conformal.hpp added them).
  Calibration calibration() const {
    Calibration c(config.stacker, config.regimes, heading, config.head_names);
    c.set_intervals(config.intervals);
    return c;
  }
  // The same with the fitted protocol decoder selected (requires decoder_fit).
  Calibration decoded_calibration() const;
  double total_seconds() const;
  double total_cpu_seconds() const;
};

FitResult fit_calibration(const LabelledTable& calibration_rows, const FitOptions& options = {});

// A named protocol preset over `options`: "paper" is the release's procedure as the paper states
// it (SLSQP with scipy's default tolerance, ftol 1e-6, at most 300 iterations counted as NLopt
// evaluations; gate head0; six quantile cut points, i.e. seven buckets, unless boundaries are
// given, e.g. paper_cut_points(); the 20-degree heading grid of Eq. heading; convex weights on
// the candidates as they are; no comparison solver); "rasr" leaves the options as they are. Throws
// rasr::InvalidArgument naming an unknown preset.
void apply_protocol(FitOptions& options, const std::string& protocol);
// What produced the numbers: solver (and its tolerance), gate, cut-point rule, heading grid, and
// `rasr_choices`: every choice the paper leaves open, as rasr made it.
nlohmann::json protocol_json(const FitOptions& options, const std::string& protocol);

// One ablation method's outputs and scores on a table. The rows of Tables 1 and 2 of the RASR
// paper come first, named as there (paper_table, paper_name, calibrated: the paper's check mark
// = the protocol-specific calibration, i.e. the regime calibrator fitted on that row's own
// estimate), each with what the paper states of it and what rasr chose where the paper is
// silent (paper_states, rasr_choice); rasr's own rows follow, marked as additions. Rows:
//   raw_mast3r (T1, with distance_geo)  Raw MASt3R, no calibration: distance_geo itself, raw phi.
//   global_scale_calibration_t1 (T1)    Global scale calibration: the estimate of Table 2's
//                                       calibrated global row.
//   global_scale_calibration (T2, no)   one unsnapped affine of the global convex combination g
//                                       of the four heads; heading transform.
//   global_scale_calibration_calibrated (T2, yes)  that estimate through regimes fitted on it.
//   bucketed_stacking (T2, no)          the range-aware convex mixture r, unsnapped.
//   full_rasr (T2, yes)                 r through the regime calibrator; heading transform.
//   best_single_head (T2, yes)          the best head in place of the pool: its gate, its value,
//                                       one spread segment, regimes fitted on it.
//   raw_heading_predictor (T2, yes)     full RASR's distance, raw phi (no heading transform).
// Additions: with distance_geo the global rows on it (global_scale_calibration_geo[_calibrated]);
// the global rows on the best head (global_scale_calibration_best_head[_calibrated]);
// uncalibrated_best_head (raw candidate, raw phi); best_head_global_snap (one snapped affine of
// the best head); global_convex_stacking (g itself, Figure 4's baseline); bucketed_stacking_
// global_snap (r with one snapped affine); full_rasr_protocol_decoder (when the decoder was
// fitted). Self-pairs (table.self_pair) score (0, 0) in every row, as the runtime returns them.
struct AblationRow {
  std::string key;          // "full_rasr", "best_single_head", ...
  std::string name;         // as in Table 2, or the addition's name
  std::string description;  // what the distance and the heading are
  bool paper_row = false;   // a row of the paper's Table 1 or 2 (else a rasr addition)
  int paper_table = 0;      // 1 or 2 (0: a rasr addition)
  std::string paper_name;   // the paper's row text, e.g. "Global scale calibration"
  bool calibrated = false;  // the paper's check mark: protocol-specific calibration
  std::string proxy;        // the distance estimate u_i the row is built on
  std::string paper_states; // paper rows: what the paper says of the row
  std::string rasr_choice;  // paper rows: what rasr chose where the paper is silent
  Metrics metrics;
  std::vector<double> distance;  // per-row outputs (kept for the plots)
  std::vector<double> heading;
};

struct Ablation {
  std::size_t rows = 0;
  std::size_t scenes = 0;
  std::size_t invalid_excluded = 0;  // of the scored table, left out when read
  std::size_t self_pairs = 0;        // scored as (0, 0)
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

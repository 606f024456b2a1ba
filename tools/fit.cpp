// rasr-fit: fit every RASR calibration parameter from labelled pairs and report the ablation on
// held-out scenes.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <iostream>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/driver.hpp"
#include "rasr/io/output_file.hpp"
#include "rasr/io/progress.hpp"
#ifdef RASR_FIT_WITH_TRAINING
#include "rasr/fit/train_heads.hpp"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-fit: fit the RASR range-aware calibration (stacker cut points and convex weights, regime\n"
      "calibrator, heading transform) from labelled pairs, in the released config format.\n\n"
      "Input (--calibration-table): a CSV with the columns\n"
      "  scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred\n"
      "(extra columns ignored; rasr-synth writes this format), or a rasr-pairuav --out folder of a\n"
      "labelled split (features.csv, heading_predictions.csv, heads/distance_head_*.csv joined by\n"
      "manifest_index; its distance_geo adds Table 1's rows). With --holdout-fraction F, a seeded\n"
      "share F of the scenes is held out: the fit uses the other scenes only, and the report scores\n"
      "the ablation (best single head, global calibration with/without protocol calibration, global\n"
      "and bucketed convex stacking, full RASR) on the held-out scenes. With --diagnostic-table DIAG.csv (the paper's\n"
      "protocol: a separate scene-disjoint diagnostic set) it fits on all of --calibration-table and scores DIAG.\n"
      "Rows whose is_valid is false are left out of both and counted; a distance_geo column (the pose\n"
      "fit's geometric distance) adds Table 1's rows; image_a/image_b make self-pairs score (0, 0).\n"
      "--protocol paper fits as the paper states: SLSQP, scipy's default tolerance, 300 iterations, gate head0,\n"
      "the 20-degree heading grid, weights on the candidates as they are; --cut-points paper takes its six cut\n"
      "points. Every affine fit follows the data's scale (no fixed window); the report lists rasr's choices.\n\n"
      "Outputs in --out: lastmeter_config.json and heading_transform.json (use them with\n"
      "rasr-calibrate --calibration ... --heading-transform ...), report.md, report.json, plots/*.png and,\n"
      "with a hold-out, holdout/ (the held-out rows as rasr-calibrate inputs plus labels.csv).\n\n"
      "Examples:\n"
      "  rasr-synth --out synth.csv\n"
      "  rasr-fit --calibration-table synth.csv --out fit/ --holdout-fraction 0.3 --seed 7\n"
      "  rasr-fit --calibration-table cal.csv --diagnostic-table diag.csv --protocol paper --out fit/\n"
      "  rasr-fit --calibration-table calib.csv --out fit/ --protocol paper --cut-points paper\n"};
  std::string calib, out_dir, solver = "exact", gate = "head0", cut_points;
  rasr::fit::FitRun fit;
  rasr::fit::FitOptions& options = fit.options;
  double& holdout_fraction = fit.holdout_fraction;
  std::vector<double> bias_range = {options.regimes.affine.bias_min, options.regimes.affine.bias_max};
  std::vector<double> scale_range = {options.regimes.affine.scales.min, options.regimes.affine.scales.max};
  bool no_compare = false, no_plots = false, no_export = false, quiet = false;
  app.add_flag("--quiet", quiet, "no progress on stderr (warnings still)");
  app.add_option("--calibration-table", calib, "labelled calibration CSV or job folder (old spelling: --calib)")->check(CLI::ExistingPath);
  app.add_option("--diagnostic-table", fit.diag,
                 "labelled diagnostic CSV or job folder to score on, not a hold-out (old spelling: --diag)")
      ->check(CLI::ExistingPath);
  app.add_option("--protocol", fit.protocol, "paper (the paper's SLSQP preset) or rasr (the flags as given)")
      ->check(CLI::IsMember({"paper", "rasr"}))
      ->capture_default_str();
  app.add_option("--out", out_dir, "output directory (created if needed)")->required();
  app.add_option("--solver", solver, "convex-weight solver: exact (LP, GLPK) or slsqp (NLopt, as the paper)")
      ->check(CLI::IsMember({"exact", "slsqp"}))
      ->capture_default_str();
  app.add_flag("--no-compare", no_compare, "run only the chosen solver (default: both, objectives reported)");
  app.add_option("--holdout-fraction", holdout_fraction, "share of scenes held out for the report (0: none)")
      ->check(CLI::Range(0.0, 0.95))
      ->capture_default_str();
  app.add_option("--seed", fit.seed, "seed of the scene split")->capture_default_str();
  app.add_option("--gate", gate, "range proxy: head<k>, median or mean")->capture_default_str();
  app.add_option("--buckets", options.buckets, "buckets from quantile cut points of |gate|")->capture_default_str();
  app.add_option("--cut-points,--boundaries", cut_points,
                 "stacker cut points: paper (5.6,14.2,33.7,53.8,77.4,114.8 m), quantile (default) or values");
  app.add_option("--min-bucket-rows", options.min_bucket_rows, "below: the bucket uses the global weights")
      ->capture_default_str();
  app.add_option("--segments", options.regimes.segments, "spread segments per (bucket, sign) cell")
      ->capture_default_str();
  app.add_option("--min-cell-rows", options.regimes.min_cell_rows, "below: a cell takes its bucket's rule")
      ->capture_default_str();
  app.add_option("--min-segment-rows", options.regimes.min_segment_rows, "below: a segment takes its cell's rule")
      ->capture_default_str();
  app.add_option("--scale-range", scale_range, "snapped affine fits' scale window, times each fit's free scale")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--scale-step", options.regimes.affine.scales.coarse, "coarse step of that window (a multiplier)")
      ->capture_default_str();
  app.add_option("--scale-fine-step", options.regimes.affine.scales.fine, "fine step around the best (a multiplier)")
      ->capture_default_str();
  app.add_option("--bias-range", bias_range, "bias window (MIN,MAX m) around each fit's free bias")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--grid-step", options.regimes.affine.step, "command grid step (m)")->capture_default_str();
  app.add_option("--coverage", fit.conformal.coverage,
                 "nominal coverage of the calibrated intervals written into lastmeter_config.json (split conformal "
                 "on a scene-disjoint quarter of the fit rows; 0: none)")
      ->check(CLI::Range(0.0, 0.999))->capture_default_str();
  app.add_flag("--synthetic", fit.synthetic, "label the report as synthetic data (automatic for rasr-synth scenes)");
  app.add_flag("--no-plots", no_plots, "skip the PNG plots");
  app.add_flag("--no-export", no_export, "do not write holdout/ (the held-out rows as rasr-calibrate inputs)");
#ifdef RASR_FIT_WITH_TRAINING
  rasr::fit::HeadTrainingOptions train;
  bool train_heads = false;
  std::string features;
  app.add_flag("--train-heads", train_heads,
               "train the four head families and the public MLP on --features (LibTorch, CPU) and write\n"
               "checkpoints in the released layout to OUT/heads/");
  app.add_option("--features", features, "feature CSV for --train-heads (rasr-synth --features writes one)")
      ->check(CLI::ExistingFile);
  app.add_option("--epochs", train.epochs, "training epochs per head")->capture_default_str();
  app.add_option("--train-seed", train.seed, "LibTorch seed")->capture_default_str();
#endif
  // --calib / --diag read like rasr-calibrate's --calibration (a config file): renamed, kept one release.
  if (auto rc = rasr::cli::parse(app, "rasr-fit", argc, argv,
                                 {{"--calib", "--calibration-table"}, {"--diag", "--diagnostic-table"}}))
    return *rc;
  if (quiet) rasr::io::set_log_sink(rasr::cli::quiet_sink());

  return rasr::cli::guarded("rasr-fit", [&] {
    const fs::path out(out_dir);
    json summary = json::object();
#ifdef RASR_FIT_WITH_TRAINING
    if (train_heads) {
      if (features.empty()) throw rasr::InvalidArgument("--train-heads needs --features FILE");
      train.holdout_fraction = holdout_fraction;
      train.split_seed = fit.seed;
      const auto heads = rasr::fit::train_heads_from_csv(features, out / "heads", train);
      rasr::io::write_json_file(out / "heads" / "training_summary.json", heads);
      summary["heads"] = heads;
      if (calib.empty()) {
        std::cout << summary.dump(2) << "\n";
        return 0;
      }
    }
#endif
    if (calib.empty()) throw rasr::InvalidArgument("--calibration-table FILE is required");
    options.solver = rasr::fit::parse_weight_solver(solver);
    options.compare_solvers = !no_compare;
    options.gate = rasr::Gate::parse(gate);
    options.boundaries = rasr::fit::parse_cut_points(cut_points, "--cut-points");
    options.regimes.affine.bias_min = bias_range[0];
    options.regimes.affine.bias_max = bias_range[1];
    options.regimes.affine.scales.min = scale_range[0];
    options.regimes.affine.scales.max = scale_range[1];

    fit.calib = calib;
    fit.out = out;
    fit.plots = !no_plots;
    fit.export_holdout = !no_export;
    summary.update(rasr::fit::run_fit(fit));
    std::cout << summary.dump(2) << "\n";
    return 0;
  });
}

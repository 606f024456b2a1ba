// rasr-fit: fit every RASR calibration parameter from labelled pairs and report the ablation on
// held-out scenes.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>

#include "rasr/error.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/fit/table_io.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/format.hpp"
#ifdef RASR_FIT_WITH_TRAINING
#include "rasr/fit/train_heads.hpp"
#endif

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The held-out rows in rasr-calibrate's input layout, plus their labels for rasr-eval.
json export_holdout(const fs::path& dir, const rasr::fit::LabelledTable& t) {
  json files = json::object();
  auto write = [&](const std::string& name, const std::string& header,
                   const std::function<std::string(std::size_t)>& value) {
    rasr::formats::AtomicFile f(dir / name);
    std::string buf = "manifest_index,scene_id,pair_id," + header + "\n";
    for (std::size_t i = 0; i < t.rows(); ++i) {
      buf += fmt::format("{},{},p{},{}\n", i, t.scene_names[t.scene[i]], i, value(i));
      if (buf.size() > (1u << 20)) {
        f.write(buf);
        buf.clear();
      }
    }
    f.write(buf);
    f.commit();
    return (dir / name).string();
  };
  json heads = json::array();
  for (std::size_t m = 0; m < t.heads; ++m) {
    heads.push_back(write(t.head_names[m] + ".csv", "range_pred",
                          [&](std::size_t i) { return rasr::io::fixed_string(t.candidate(i, m), 6); }));
  }
  files["heads"] = heads;
  files["heading"] = write("heading_predictions.csv", "heading_pred",
                           [&](std::size_t i) { return rasr::io::fixed_string(t.heading_pred[i], 6); });
  files["labels"] = write("labels.csv", "range_num,heading_num",
                          [&](std::size_t i) { return fmt::format("{},{}", t.range[i], t.heading[i]); });
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-fit: fit the RASR range-aware calibration (stacker cut points and convex weights, regime\n"
      "calibrator, heading transform) from labelled pairs, in the released config format.\n\n"
      "Input (--calib): a CSV with the columns\n"
      "  scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred\n"
      "(extra columns ignored; rasr-synth writes this format). With --holdout-fraction F, a seeded\n"
      "share F of the scenes is held out: the fit uses the other scenes only, and the report scores\n"
      "the ablation (best single head, global calibration with/without protocol calibration, global\n"
      "and bucketed convex stacking, full RASR) on the held-out scenes.\n\n"
      "Outputs in --out: lastmeter_config.json and heading_transform.json (use them with\n"
      "rasr-calibrate --config ... --heading-transform ...), report.md, report.json, plots/*.png and,\n"
      "with a hold-out, holdout/ (the held-out rows as rasr-calibrate inputs plus labels.csv).\n\n"
      "Examples:\n"
      "  rasr-synth --out synth.csv\n"
      "  rasr-fit --calib synth.csv --out fit/ --holdout-fraction 0.3 --seed 7\n"
      "  rasr-fit --calib calib.csv --out fit/ --solver slsqp --boundaries 5.6,14.2,33.7,53.75,77.4,114.8\n"};
  std::string calib, out_dir, solver = "exact", gate = "head0";
  double holdout_fraction = 0;
  std::uint64_t seed = 0;
  rasr::fit::FitOptions options;
  std::vector<double> bias_range = {options.regimes.affine.bias_min, options.regimes.affine.bias_max};
  std::vector<double> scale_range = {options.regimes.affine.scales.min, options.regimes.affine.scales.max};
  bool no_compare = false, no_plots = false, synthetic = false, no_export = false;
  app.add_option("--calib", calib, "labelled calibration CSV")->check(CLI::ExistingFile);
  app.add_option("--out", out_dir, "output directory (created if needed)")->required();
  app.add_option("--solver", solver, "convex-weight solver: exact (LP, GLPK) or slsqp (NLopt, as the paper)")
      ->check(CLI::IsMember({"exact", "slsqp"}))
      ->capture_default_str();
  app.add_flag("--no-compare", no_compare, "run only the chosen solver (default: both, objectives reported)");
  app.add_option("--holdout-fraction", holdout_fraction, "share of scenes held out for the report (0: none)")
      ->check(CLI::Range(0.0, 0.95))
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of the scene split")->capture_default_str();
  app.add_option("--gate", gate, "range proxy: head<k>, median or mean")->capture_default_str();
  app.add_option("--buckets", options.buckets, "buckets from quantile cut points of |gate|")->capture_default_str();
  app.add_option("--boundaries", options.boundaries, "explicit stacker boundaries (comma separated, increasing)")
      ->delimiter(',');
  app.add_option("--min-bucket-rows", options.min_bucket_rows, "below: the bucket uses the global weights")
      ->capture_default_str();
  app.add_option("--segments", options.regimes.segments, "spread segments per (bucket, sign) cell")
      ->capture_default_str();
  app.add_option("--min-cell-rows", options.regimes.min_cell_rows, "below: a cell takes its bucket's rule")
      ->capture_default_str();
  app.add_option("--min-segment-rows", options.regimes.min_segment_rows, "below: a segment takes its cell's rule")
      ->capture_default_str();
  app.add_option("--scale-range", scale_range, "scale grid range of the snapped affine fits (MIN,MAX)")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--scale-step", options.regimes.affine.scales.coarse, "coarse scale grid step")->capture_default_str();
  app.add_option("--scale-fine-step", options.regimes.affine.scales.fine, "fine scale step around the best")
      ->capture_default_str();
  app.add_option("--bias-range", bias_range, "bias window of the exact bias sweep (MIN,MAX, metres)")
      ->delimiter(',')
      ->expected(2);
  app.add_option("--grid-step", options.regimes.affine.step, "command grid step (m)")->capture_default_str();
  app.add_flag("--synthetic", synthetic, "label the report as synthetic data (automatic for rasr-synth scenes)");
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
  CLI11_PARSE(app, argc, argv);

  try {
    const fs::path out(out_dir);
    json summary = json::object();
#ifdef RASR_FIT_WITH_TRAINING
    if (train_heads) {
      if (features.empty()) throw rasr::InvalidArgument("--train-heads needs --features FILE");
      train.holdout_fraction = holdout_fraction;
      train.split_seed = seed;
      const auto heads = rasr::fit::train_heads_from_csv(features, out / "heads", train);
      rasr::formats::write_file_atomically(out / "heads" / "training_summary.json", heads.dump(2) + "\n");
      summary["heads"] = heads;
      if (calib.empty()) {
        std::cout << summary.dump(2) << "\n";
        return 0;
      }
    }
#endif
    if (calib.empty()) throw rasr::InvalidArgument("--calib FILE is required");
    options.solver = rasr::fit::parse_weight_solver(solver);
    options.compare_solvers = !no_compare;
    options.gate = rasr::Gate::parse(gate);
    options.regimes.affine.bias_min = bias_range[0];
    options.regimes.affine.bias_max = bias_range[1];
    options.regimes.affine.scales.min = scale_range[0];
    options.regimes.affine.scales.max = scale_range[1];

    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    const rasr::fit::LabelledTable table = rasr::fit::read_labelled_table(calib);
    const double load_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double load_cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    if (!synthetic && !table.scene_names.empty() && table.scene_names[0].rfind("synthetic_scene_", 0) == 0) synthetic = true;

    rasr::fit::LabelledTable fit_rows, holdout_rows;
    const bool has_holdout = holdout_fraction > 0;
    if (has_holdout) {
      const auto split = rasr::fit::split_by_scene(table.scene, holdout_fraction, seed);
      fit_rows = table.subset(split.first);
      holdout_rows = table.subset(split.second);
    } else {
      fit_rows = table;
    }
    std::cerr << fmt::format("rasr-fit: fitting on {} rows{}\n", fit_rows.rows(),
                             has_holdout ? fmt::format(", holding out {} rows", holdout_rows.rows()) : "");
    rasr::fit::FitResult fit = rasr::fit::fit_calibration(fit_rows, options);
    fit.timings.insert(fit.timings.begin(), {"load_csv", load_seconds, load_cpu});

    json run = {{"calib", calib},         {"solver", solver}, {"holdout_fraction", holdout_fraction},
                {"seed", seed},           {"synthetic", synthetic}, {"input_rows", table.rows()},
                {"input_scenes", table.scene_names.size()}};
    rasr::fit::save_fitted_config(out, fit, run);
    summary["config"] = (out / "lastmeter_config.json").string();
    summary["heading_transform"] = (out / "heading_transform.json").string();

    std::optional<rasr::fit::Ablation> ablation;
    if (has_holdout) {
      ablation = rasr::fit::evaluate_ablation(fit, holdout_rows);
      if (!no_plots) {
        const auto bins = rasr::fit::compare_by_distance(holdout_rows, ablation->at("full_rasr").distance,
                                                         ablation->at("global_convex_stacking").distance);
        rasr::fit::plot_distance_bins(out / "plots" / "distance_error_by_range.png", bins, "full RASR",
                                      "global convex stacking");
        json bin_json = json::array();
        for (std::size_t j = 0; j < bins.counts.size(); ++j) {
          bin_json.push_back({{"from", bins.edges[j]}, {"to", bins.edges[j + 1]}, {"rows", bins.counts[j]},
                              {"full_rasr", bins.method_error[j]}, {"global_convex_stacking", bins.baseline_error[j]},
                              {"relative_reduction", bins.reduction[j]}});
        }
        run["distance_bins"] = bin_json;
      }
      if (!no_export) summary["holdout"] = export_holdout(out / "holdout", holdout_rows);
    }
    if (!no_plots) {
      rasr::fit::plot_weight_heatmap(out / "plots" / "mixture_weights.png", fit.config.stacker, fit.config.head_names);
      run["plots"] = has_holdout ? json::array({"plots/distance_error_by_range.png", "plots/mixture_weights.png"})
                                 : json::array({"plots/mixture_weights.png"});
    }
    const json report = rasr::fit::report_json(fit, ablation ? &*ablation : nullptr, run);
    rasr::formats::write_file_atomically(out / "report.json", report.dump(2) + "\n");
    rasr::formats::write_file_atomically(out / "report.md",
                                    rasr::fit::report_markdown(fit, ablation ? &*ablation : nullptr, run));
    summary["report_md"] = (out / "report.md").string();
    summary["report_json"] = (out / "report.json").string();
    if (!no_plots) summary["plots"] = (out / "plots").string();
    summary["fit_rows"] = fit.rows;
    summary["timings_seconds"] = report["timings_seconds"];
    summary["cpu_seconds"] = report["cpu_seconds"];
    if (ablation) {
      json methods = json::object();
      for (const auto& m : ablation->methods) methods[m.key] = m.metrics.distance_rel_error;
      summary["holdout_distance_rel_error"] = methods;
    }
    std::cout << summary.dump(2) << "\n";
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-fit: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

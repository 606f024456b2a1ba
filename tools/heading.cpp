// rasr-heading: heading estimates (phi, degrees) per pair, written as heading_predictions.csv
// (column heading_pred) for rasr-calibrate. Three subcommands:
//   fit        the public ridge sin/cos baseline on a labelled feature table -> model JSON
//   predict    that baseline on a feature table -> heading_predictions.csv
//   geometric  the Umeyama yaw of the backbone's point maps (rasr-backbone --out folders)
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <iostream>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/heading/tables.hpp"
#include "rasr/io/config.hpp"
#include "rasr/heading/files.hpp"

namespace rh = rasr::heading;

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-heading: per-pair heading estimates (phi, degrees) for rasr-calibrate.\n\n"
      "  fit        fit the public from-scratch baseline (ridge regression of sin and cos of the\n"
      "             heading on the standardised descriptor) on a labelled feature table\n"
      "  predict    run a fitted baseline on a feature table\n"
      "  geometric  heading from the backbone's point maps (confidence-weighted Umeyama fit of\n"
      "             the relative rotation, yaw about the camera's vertical axis, both directions\n"
      "             combined by the circular ensemble)\n\n"
      "predict and geometric write heading_predictions.csv: the metadata columns of the input\n"
      "(manifest_index, scene_id, pair_id, json_rel_path, image_a, image_b when present) and\n"
      "heading_pred (%.6f, degrees in [0, 360)); geometric adds distance_geo, the same fits' signed\n"
      "distance (metres, uncalibrated). Outputs are written to a temporary name and\n"
      "renamed, so a failed run leaves nothing half-written.\n\n"
      "Examples:\n"
      "  rasr-heading fit --features train_features.csv --out heading_ridge.json\n"
      "  rasr-heading predict --features features.csv --model heading_ridge.json --out heading_predictions.csv\n"
      "  rasr-heading geometric --pointmaps dump/ --out heading_predictions.csv\n"
      "  rasr-heading geometric --manifest pairs.csv --out heading_predictions.csv"};
  app.require_subcommand(1);
  app.fallthrough();  // --quiet may follow the subcommand
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress on stderr");

  // fit
  auto* fit = app.add_subcommand("fit", "fit the ridge sin/cos baseline; writes the model JSON");
  std::string fit_features, fit_output;
  rh::RidgeTableOptions fit_options;
  std::vector<std::string> metadata_columns;
  fit->add_option("--features", fit_features, "labelled feature table (CSV)")->required()->check(CLI::ExistingFile);
  fit->add_option("--out", fit_output, "model JSON to write (model_type public_heading_ridge_sincos)")->required();
  fit->add_option("--target-column", fit_options.target_column, "heading label column, degrees")->capture_default_str();
  fit->add_option("--metadata-column", metadata_columns,
                  "a column that is not a feature (repeatable; default: manifest_index, scene_id, pair_id, "
                  "json_rel_path, image_a, image_b, heading_num, range_num, range_true, heading_true, is_valid, "
                  "failure_reason, pair_wall_seconds)");
  fit->add_option("--ridge-alpha", fit_options.alpha, "ridge penalty on the weights (not the bias)")->capture_default_str();
  fit->add_option("--limit", fit_options.limit, "read at most this many rows (0: all)");

  // predict
  auto* predict = app.add_subcommand("predict", "run a fitted baseline; writes heading_predictions.csv");
  std::string pred_features, pred_model, pred_output = "heading_predictions.csv", non_finite = "skip";
  std::size_t pred_limit = 0;
  predict->add_option("--features", pred_features, "feature table (CSV) with the model's feature columns")
      ->required()
      ->check(CLI::ExistingFile);
  predict->add_option("--model", pred_model, "model JSON from 'rasr-heading fit' (or the release's)")
      ->required()
      ->check(CLI::ExistingFile);
  predict->add_option("--out", pred_output, "output CSV")->capture_default_str();
  predict->add_option("--non-finite", non_finite,
                      "rows with a non-finite feature: skip (the reference; rows are dropped), mean (use the "
                      "training mean; keeps rows aligned with the distance heads) or fail")
      ->check(CLI::IsMember({"skip", "mean", "fail"}))
      ->capture_default_str();
  predict->add_option("--limit", pred_limit, "read at most this many rows (0: all)");

  // geometric
  auto* geometric = app.add_subcommand("geometric", "heading from point maps; writes heading_predictions.csv");
  std::vector<std::string> pointmaps;
  std::string manifest, geo_output = "heading_predictions.csv", manifest_column = "pointmaps";
  rh::GeometricTableOptions options;
  auto* pm = geometric->add_option("--pointmaps", pointmaps,
                                   "rasr-backbone --out folder, or a file prefix P of P.pred1_pts3d.npy, "
                                   "P.pred2_pts3d_in_other_view.npy, P.pred1_conf.npy, P.pred2_conf.npy (repeatable)");
  auto* mf = geometric->add_option("--manifest", manifest,
                                   "CSV with a column of such folders/prefixes (relative to the CSV) and metadata "
                                   "columns to carry over")
                 ->check(CLI::ExistingFile);
  pm->excludes(mf);
  geometric->add_option("--manifest-column", manifest_column, "the manifest's point-map column")->capture_default_str();
  geometric->add_option("--out", geo_output, "output CSV")->capture_default_str();
  rasr::cli::add_geometric_options(*geometric, options.geometric);
  geometric->add_flag("--diagnostics", options.diagnostics,
                      "also write yaw_ab_deg, yaw_ba_deg, scale_ab, scale_ba, inliers_ab, inliers_ba");

  if (auto rc = rasr::cli::parse(app, "rasr-heading", argc, argv)) return *rc;

  return rasr::cli::guarded("rasr-heading", [&] {
    if (*fit) {
      if (!metadata_columns.empty()) fit_options.metadata_columns = metadata_columns;
      fit_options.progress = !quiet;
      const auto t = rh::fit_ridge_heading_table(fit_features, fit_options);
      rasr::io::save_ridge_heading_model(fit_output, t.model);
      std::cout << fmt::format("{{\n  \"model\": \"{}\",\n  \"rows\": {},\n  \"skipped_rows\": {},\n  \"features\": {}\n}}\n",
                               fit_output, t.rows, t.skipped, t.model.feature_names.size());
    } else if (*predict) {
      const auto model = rasr::io::load_ridge_heading_model(pred_model);
      const auto t = rh::predict_ridge_headings(model, pred_features, pred_output,
                                                      rh::parse_non_finite(non_finite), pred_limit, !quiet);
      if (t.skipped > 0) {
        std::cerr << fmt::format(
            "rasr-heading: warning: {} rows with non-finite features were skipped (as the reference does); the "
            "output has fewer rows than {} - use --non-finite mean to keep rows aligned\n",
            t.skipped, pred_features);
      }
      std::cout << fmt::format("{{\n  \"heading_csv\": \"{}\",\n  \"rows\": {},\n  \"skipped_rows\": {}\n}}\n", pred_output,
                               t.rows, t.skipped);
    } else {
      if (pointmaps.empty() && manifest.empty()) {
        throw rasr::InvalidArgument("geometric: give --pointmaps DIR... or --manifest pairs.csv");
      }
      options.progress = !quiet;
      const auto sources = manifest.empty() ? rh::point_map_sources(pointmaps) : rh::point_map_manifest(manifest, manifest_column);
      const std::size_t rows = rh::write_geometric_headings(sources, geo_output, options);
      std::cout << fmt::format("{{\n  \"heading_csv\": \"{}\",\n  \"rows\": {}\n}}\n", geo_output, rows);
    }
    return 0;
  });
}

// rasr-heading: heading estimates (phi, degrees) per pair, written as heading_predictions.csv
// (column heading_pred) for rasr-calibrate. Three subcommands:
//   fit        the public ridge sin/cos baseline on a labelled feature table -> model JSON
//   predict    that baseline on a feature table -> heading_predictions.csv
//   geometric  the Umeyama yaw of the backbone's point maps (rasr-backbone --dump folders)
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/heading_files.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/io/progress.hpp"

namespace fs = std::filesystem;
namespace rh = rasr::heading;

namespace {

std::string fixed6(double v) { return rasr::io::heading_value(v); }

// The four arrays of a rasr-backbone dump: DIR/name.npy, or PREFIX.name.npy for a file prefix
// such as tests/data/descriptor/pair_96x128.
fs::path point_map_file(const fs::path& source, const std::string& name) {
  if (fs::is_directory(source)) return source / (name + ".npy");
  std::string prefix = source.string();
  if (!prefix.empty() && prefix.back() != '.') prefix += '.';
  return fs::path(prefix + name + ".npy");
}

rh::GeometricHeading geometric_from(const fs::path& source, const rh::GeometricOptions& options) {
  const char* names[] = {"pred1_pts3d", "pred2_pts3d_in_other_view", "pred1_conf", "pred2_conf"};
  xt::xarray<float> arrays[4];
  for (int i = 0; i < 4; ++i) {
    const fs::path file = point_map_file(source, names[i]);
    if (!fs::exists(file)) {
      throw rasr::InputError(source.string() + ": " + file.string() +
                             " not found (expected a rasr-backbone --dump folder or a PREFIX of PREFIX.pred1_pts3d.npy)");
    }
    arrays[i] = rasr::formats::read_npy_float(file);
  }
  try {
    return rh::geometric_heading(arrays[0], arrays[1], arrays[2], arrays[3], options);
  } catch (const rasr::Error& e) {
    throw rasr::InputError(source.string() + ": " + e.what());
  }
}

}  // namespace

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
      "heading_pred (%.6f, degrees in [0, 360)). Outputs are written to a temporary name and\n"
      "renamed, so a failed run leaves nothing half-written.\n\n"
      "Examples:\n"
      "  rasr-heading fit --features train_features.csv --output heading_ridge.json\n"
      "  rasr-heading predict --features features.csv --model heading_ridge.json --output heading_predictions.csv\n"
      "  rasr-heading geometric --pointmaps dump/ --output heading_predictions.csv\n"
      "  rasr-heading geometric --manifest pairs.csv --output heading_predictions.csv"};
  app.require_subcommand(1);
  app.fallthrough();  // --quiet may follow the subcommand
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress on stderr");

  // fit
  auto* fit = app.add_subcommand("fit", "fit the ridge sin/cos baseline; writes the model JSON");
  std::string fit_features, fit_output, target_column = "heading_num";
  std::vector<std::string> metadata_columns;
  double alpha = 1e-2;
  std::size_t fit_limit = 0;
  fit->add_option("--features", fit_features, "labelled feature table (CSV)")->required()->check(CLI::ExistingFile);
  fit->add_option("--output", fit_output, "model JSON to write (model_type public_heading_ridge_sincos)")->required();
  fit->add_option("--target-column", target_column, "heading label column, degrees")->capture_default_str();
  fit->add_option("--metadata-column", metadata_columns,
                  "a column that is not a feature (repeatable; default: manifest_index, scene_id, pair_id, "
                  "json_rel_path, image_a, image_b, heading_num, range_num, range_true, heading_true, is_valid, "
                  "failure_reason, pair_wall_seconds)");
  fit->add_option("--ridge-alpha", alpha, "ridge penalty on the weights (not the bias)")->capture_default_str();
  fit->add_option("--limit", fit_limit, "read at most this many rows (0: all)");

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
  predict->add_option("--output", pred_output, "output CSV")->capture_default_str();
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
  std::vector<double> axis;
  bool diagnostics = false, rigid = false;
  rh::GeometricOptions options;
  auto* pm = geometric->add_option("--pointmaps", pointmaps,
                                   "rasr-backbone --dump folder, or a file prefix P of P.pred1_pts3d.npy, "
                                   "P.pred2_pts3d_in_other_view.npy, P.pred1_conf.npy, P.pred2_conf.npy (repeatable)");
  auto* mf = geometric->add_option("--manifest", manifest,
                                   "CSV with a column of such folders/prefixes (relative to the CSV) and metadata "
                                   "columns to carry over")
                 ->check(CLI::ExistingFile);
  pm->excludes(mf);
  geometric->add_option("--manifest-column", manifest_column, "the manifest's point-map column")->capture_default_str();
  geometric->add_option("--output", geo_output, "output CSV")->capture_default_str();
  geometric->add_option("--vertical-axis", axis, "camera vertical axis x y z (default 0 1 0: OpenCV +y, down)")
      ->expected(3);
  geometric->add_option("--min-confidence", options.min_confidence, "drop points below this confidence")
      ->capture_default_str();
  geometric->add_option("--robust-iterations", options.robust_iterations, "outlier-rejection refits (0: plain fit)")
      ->capture_default_str();
  geometric->add_option("--outlier-sigmas", options.outlier_sigmas, "outlier threshold in robust sigmas")
      ->capture_default_str();
  geometric->add_flag("--rigid", rigid, "fit a rigid motion (no scale) instead of a similarity");
  geometric->add_flag("--diagnostics", diagnostics,
                      "also write yaw_ab_deg, yaw_ba_deg, scale_ab, scale_ba, inliers_ab, inliers_ba");

  CLI11_PARSE(app, argc, argv);

  try {
    if (*fit) {
      rasr::io::HeadingReadOptions read;
      const auto& defaults = rasr::io::non_feature_columns();
      read.excluded = std::set<std::string>(defaults.begin(), defaults.end());
      if (!metadata_columns.empty()) read.excluded = std::set<std::string>(metadata_columns.begin(), metadata_columns.end());
      read.target_column = target_column;
      read.limit = fit_limit;
      read.progress = !quiet;
      const rasr::io::HeadingFeatures t = rasr::io::read_heading_features(fit_features, read);
      if (t.rows.empty()) {
        throw rasr::InputError(fit_features + ": no usable rows (every row has a non-finite feature or label)");
      }
      const auto x = t.matrix();
      auto y = xt::xtensor<double, 1>::from_shape({t.targets.size()});
      std::copy(t.targets.begin(), t.targets.end(), y.begin());
      auto model = rh::RidgeHeadingModel::fit(x, y, t.names, alpha, target_column);
      rasr::formats::write_file_atomically(fit_output, model.to_json().dump(2) + "\n");
      std::cout << fmt::format("{{\n  \"model\": \"{}\",\n  \"rows\": {},\n  \"skipped_rows\": {},\n  \"features\": {}\n}}\n",
                               fit_output, t.rows.size(), t.skipped, t.names.size());
    } else if (*predict) {
      const auto model = rh::RidgeHeadingModel::from_json(rasr::io::read_json_file(pred_model), pred_model);
      const auto t = rasr::io::predict_ridge_headings(model, pred_features, pred_output,
                                                      rasr::io::parse_non_finite(non_finite), pred_limit, !quiet);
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
      if (!axis.empty()) options.vertical_axis = Eigen::Vector3d(axis[0], axis[1], axis[2]);
      if (!(options.vertical_axis.norm() > 0)) throw rasr::InvalidArgument("--vertical-axis must not be zero");
      options.with_scale = !rigid;
      std::vector<fs::path> sources;
      std::vector<std::string> metadata_names;
      std::vector<std::vector<std::string>> metadata;
      if (!manifest.empty()) {
        rasr::io::CsvReader csv(manifest);
        const std::size_t column = csv.require_column(manifest_column);
        std::vector<std::size_t> meta_columns;
        for (const auto& name : rasr::io::heading_metadata_columns()) {
          if (auto c = csv.column(name)) {
            meta_columns.push_back(*c);
            metadata_names.push_back(name);
          }
        }
        const fs::path base = fs::path(manifest).parent_path();
        while (csv.next()) {
          const fs::path p(std::string(csv.field(column)));
          sources.push_back(p.is_absolute() ? p : base / p);
          std::vector<std::string> meta;
          for (std::size_t c : meta_columns) meta.emplace_back(csv.field(c));
          metadata.push_back(std::move(meta));
        }
      } else {
        metadata_names = {"pointmaps"};
        for (const auto& p : pointmaps) {
          sources.emplace_back(p);
          metadata.push_back({p});
        }
      }
      std::vector<double> headings;
      std::vector<std::vector<std::string>> extra;
      rasr::io::Progress progress("rasr-heading geometric", sources.size(), "pairs");
      for (std::size_t i = 0; i < sources.size(); ++i) {
        const auto geo = geometric_from(sources[i], options);
        headings.push_back(geo.heading_deg);
        if (diagnostics) {
          extra.push_back({fixed6(geo.ab.yaw_deg), fixed6(geo.ba.yaw_deg), fixed6(geo.ab.fit.scale),
                           fixed6(geo.ba.fit.scale), std::to_string(geo.ab.inliers), std::to_string(geo.ba.inliers)});
        }
        if (!quiet) progress.update(i + 1);
      }
      if (!quiet) progress.finish();
      std::vector<std::string> extra_names;
      if (diagnostics) extra_names = {"yaw_ab_deg", "yaw_ba_deg", "scale_ab", "scale_ba", "inliers_ab", "inliers_ba"};
      rasr::io::write_heading_predictions(geo_output, metadata_names, metadata, headings, extra_names, extra);
      std::cout << fmt::format("{{\n  \"heading_csv\": \"{}\",\n  \"rows\": {}\n}}\n", geo_output, headings.size());
    }
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-heading: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "rasr-heading: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

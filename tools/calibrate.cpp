// rasr-calibrate: four distance-head CSVs and a heading CSV in, the PairUAV submission out.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <optional>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/batch/verify.hpp"
#include "rasr/io/frozen_manifest.hpp"
#include "rasr/io/paths.hpp"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{
      "rasr-calibrate: apply the RASR per-pair command calibration (bucketed convex stacker, regime\n"
      "calibrator, 2.5 m grid snap, heading transform, self-pair rule) to aligned CSV files.\n\n"
      "Inputs are CSV files with a header; rows are aligned by position and checked on\n"
      "manifest_index/scene_id/pair_id where present. Each head CSV needs a range_pred column,\n"
      "the heading CSV a heading_pred column (degrees). Outputs in --out: distance_col.csv,\n"
      "heading_col.csv, result.txt (\"heading distance\" per line) and result.zip.\n\n"
      "Counts: inputs of 1,000,000 rows or more are taken as PairUAV's official test split and must\n"
      "hold its 2,773,116 rows and 51,354 self-pairs (as the release's packager checks by default);\n"
      "--expected-rows / --expected-self-pairs set other counts, --no-expected-counts none.\n\n"
      "--verify MANIFEST proves a reproduction: MANIFEST is the release's frozen_artifacts_manifest.json\n"
      "(bundled: models/rasr-pairuav-2026/frozen_artifacts_manifest.json). Inputs are matched to its\n"
      "entries by file name; their sizes and SHA-256 are checked before calibrating, result.txt's and\n"
      "result.zip's SHA-256 and the row and self-pair counts after. One line per check on stdout, then\n"
      "\"reproduced the official submission\"; exit status 0 only when every check passed.\n\n"
      "Examples:\n"
      "  rasr-calibrate --heads a.csv b.csv c.csv d.csv --heading heading_predictions.csv --out out/\n"
      "  rasr-calibrate --heads frozen/distance_head_{a,b,c,d}.csv --heading frozen/heading_predictions.csv \\\n"
      "      --out exact/ --verify models/rasr-pairuav-2026/frozen_artifacts_manifest.json\n"};
  std::vector<std::string> heads;
  std::string heading_csv, config, heading_transform, out_dir, verify;
  std::size_t expected_rows = 0;
  std::optional<std::size_t> expected_self_pairs;
  bool quiet = false, no_expected_counts = false;
  app.add_option("--heads", heads, "distance head CSVs, in the config's head order (distance_head_a..d)")
      ->required()
      ->expected(1, -1)
      ->check(CLI::ExistingFile);
  app.add_option("--heading", heading_csv, "heading CSV with a heading_pred column")->required()->check(CLI::ExistingFile);
  app.add_option("--calibration", config, "calibration config (default: bundled release lastmeter_config.json)");
  app.add_option("--heading-transform", heading_transform,
                 "heading transform (default: bundled release heading_transform.json)");
  app.add_option("--out", out_dir, "output directory (created if needed)")->required();
  app.add_option("--expected-rows", expected_rows, "fail unless the inputs have exactly this many rows");
  app.add_option("--expected-self-pairs", expected_self_pairs,
                 "fail unless exactly this many rows are self-pairs (the official test set: 51354)");
  app.add_flag("--no-expected-counts", no_expected_counts, "no default counts for the official test split");
  app.add_option("--verify", verify, "frozen_artifacts_manifest.json to prove the reproduction against (see above)")
      ->check(CLI::ExistingFile);
  app.add_flag("--quiet", quiet, "no progress on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-calibrate", argc, argv)) return *rc;

  return rasr::cli::guarded("rasr-calibrate", [&] {
    const fs::path config_path = config.empty() ? rasr::io::release_dir() / "lastmeter_config.json" : fs::path(config);
    const fs::path heading_path =
        heading_transform.empty() ? rasr::io::release_dir() / "heading_transform.json" : fs::path(heading_transform);
    const rasr::Calibration calibration = rasr::io::load_calibration(config_path, heading_path);

    rasr::batch::CalibrateFilesOptions options;
    options.head_csvs.assign(heads.begin(), heads.end());
    options.heading_csv = heading_csv;
    options.out_dir = out_dir;
    if (expected_rows > 0) options.expected_rows = expected_rows;
    options.expected_self_pairs = expected_self_pairs;
    options.official_counts = !no_expected_counts;
    options.progress = !quiet;
    if (!verify.empty()) {
      const auto outcome = rasr::batch::calibrate_verified(calibration, options, fs::path(verify),
                                                        [](const rasr::io::VerifyCheck& c) { std::cout << c.line << std::endl; });
      std::cout << (outcome.reproduced ? "reproduced the official submission" : "NOT reproduced: see the FAIL lines above")
                << (outcome.manifest_name.empty() ? "" : " (" + outcome.manifest_name + ")") << "\n";
      return outcome.reproduced ? 0 : 1;
    }
    const auto report = rasr::batch::calibrate_files(calibration, options);

    std::cout << fmt::format(
        "{{\n  \"rows\": {},\n  \"self_pairs\": {},\n  \"seconds\": {:.3f},\n  \"config\": \"{}\",\n"
        "  \"heading_transform\": \"{}\",\n  \"distance_csv\": \"{}\",\n  \"heading_csv\": \"{}\",\n"
        "  \"result_txt\": \"{}\",\n  \"result_zip\": \"{}\"\n}}\n",
        report.rows, report.self_pairs, report.seconds, config_path.string(), heading_path.string(),
        report.distance_csv.string(), report.heading_csv.string(), report.result_txt.string(),
        report.result_zip.string());
    std::cerr << "rasr-calibrate: wrote " << report.result_txt.string() << "\n";
    return 0;
  });
}

// rasr-synth: writes the SYNTHETIC PairUAV-like benchmark table (and optional feature rows).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <iostream>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table_io.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-synth: generate a SYNTHETIC, PairUAV-like labelled calibration table (not real data).\n\n"
      "Labels lie on the challenge grid (step k, |k| <= 264, |k| a multiple of 5 or one less;\n"
      "range_num = -k/2 m, heading_num = wrap180(4k) deg). Four distance candidates carry\n"
      "head-specific, range-dependent bias and noise; heading_pred is a miscalibrated noisy copy of\n"
      "the heading. The output is deterministic for a given --seed (independent of the platform).\n\n"
      "Columns: pair_id,scene_id,range_num,heading_num,distance_head_a..d,heading_pred\n"
      "(the format rasr-fit --calib reads). --features also writes head-training rows:\n"
      "pair_id,scene_id,range_num,heading_num,is_valid, then --feature-count noisy label features.\n\n"
      "Example:\n"
      "  rasr-synth --out synth.csv --rows 60000 --scenes 120 --seed 2026\n"
      "  rasr-synth --out synth.csv --features features.csv --feature-count 422 --rows 20000\n"};
  rasr::fit::SyntheticConfig config;
  std::string out, features;
  app.add_option("--out", out, "calibration CSV to write")->required();
  app.add_option("--rows", config.rows, "number of pairs")->capture_default_str();
  app.add_option("--scenes", config.scenes, "number of scenes (contiguous row blocks)")->capture_default_str();
  app.add_option("--seed", config.seed, "random seed")->capture_default_str();
  app.add_option("--near-fraction", config.near_fraction, "share of labels drawn from |k| <= 60")->capture_default_str();
  app.add_option("--heading-outlier-rate", config.heading_outlier_rate, "share of random heading estimates")
      ->capture_default_str();
  app.add_option("--features", features, "also write a feature table (head training) to this CSV");
  std::size_t feature_count = 422;
  app.add_option("--feature-count", feature_count, "feature columns of --features")->capture_default_str();
  if (auto rc = rasr::cli::parse(app, "rasr-synth", argc, argv)) return *rc;
  return rasr::cli::guarded("rasr-synth", [&] {
    if (!features.empty()) config.feature_count = feature_count;
    const rasr::fit::SyntheticGenerator generator(config);
    rasr::fit::write_synthetic_csv(out, generator);
    if (!features.empty()) rasr::fit::write_feature_csv(features, generator);
    std::cout << fmt::format("{{\"rows\": {}, \"scenes\": {}, \"seed\": {}, \"calib_csv\": \"{}\"{}}}\n", config.rows,
                             config.scenes, config.seed, out,
                             features.empty() ? std::string() : fmt::format(", \"features_csv\": \"{}\"", features));
    return 0;
  });
}

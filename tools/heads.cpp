// rasr-heads: run distance-head checkpoints over pair-feature CSVs, writing the
// distance_head_<name>.csv files that rasr-calibrate reads.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <iostream>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/batch/run_heads.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/paths.hpp"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{
      "rasr-heads: evaluate RASR distance heads (torch.save .pt checkpoints, no Python needed) on\n"
      "pair-feature CSV files and write one distance_head_<name>.csv per head into --out.\n\n"
      "Feature CSVs have a header; the 422 descriptor columns are found by the names the checkpoint\n"
      "lists (any column order). Empty, unparsable or non-finite cells count as 0; rows whose\n"
      "is_valid is not 1/true/yes are all zeros. Several --features files are read as one table.\n"
      "Outputs keep the metadata columns (manifest_index, scene_id, pair_id, json_rel_path, image_a,\n"
      "image_b, those present) and add range_pred (metres, %.6f). <name> is the checkpoint's file\n"
      "name without .pt and without a distance_head_ prefix.\n\n"
      "Head families are recognised from the checkpoint: hierarchical bucket-residual, direct\n"
      "residual regression, bucket-hybrid (the released heads) and the from-scratch public MLP.\n\n"
      "Examples:\n"
      "  rasr-heads --features test_features.csv --models models/ --out heads_out/\n"
      "  rasr-heads --features part1.csv --features part2.csv --model distance_head_c.pt --out out/\n"
      "  rasr-heads --features f.csv --release --out out/   (the bundled released head c)\n"};
  std::vector<std::string> features, models;
  std::string models_dir, out_dir;
  bool release = false, quiet = false;
  unsigned threads = 0;
  std::size_t block_rows = 1024;
  std::uint64_t limit = 0;
  app.add_option("--features", features, "feature CSV file(s), read in the order given")
      ->required()
      ->expected(1, -1)
      ->check(CLI::ExistingFile);
  auto* dir_opt = app.add_option("--models", models_dir,
                                 "directory of head checkpoints: its distance_head_*.pt files (or all *.pt)")
                      ->check(CLI::ExistingDirectory);
  auto* model_opt = app.add_option("--model", models, "a head checkpoint (.pt); may be repeated")
                        ->expected(1, -1)
                        ->check(CLI::ExistingFile);
  auto* release_opt = app.add_flag("--release", release,
                                   "use the bundled released heads (rasr-pairuav-2026/distance_head_*.pt)");
  app.add_option("--out", out_dir, "output directory (created if needed)")->required();
  app.add_option("--threads", threads, "threads (default: one per core); with 2 or more, rows are read ahead on one thread and converted and evaluated on all");
  app.add_option("--block-rows", block_rows, "rows per evaluation block and thread (default 1024)")
      ->check(CLI::Range(1, 1 << 20));
  app.add_option("--limit", limit, "stop after this many rows");
  app.add_flag("--quiet", quiet, "no progress on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-heads", argc, argv)) return *rc;
  if (dir_opt->count() + model_opt->count() + release_opt->count() == 0) {
    std::cerr << "rasr-heads: error: give --models DIR, --model FILE or --release (see --help)\n";
    return 2;
  }

  return rasr::cli::guarded("rasr-heads", [&] {
    std::vector<fs::path> checkpoints;
    if (!models_dir.empty()) {
      for (const auto& p : rasr::io::resolve_head_files(models_dir)) checkpoints.push_back(p);
    }
    if (release) {
      for (const auto& p : rasr::io::resolve_head_files(rasr::io::release_dir())) checkpoints.push_back(p);
    }
    for (const auto& m : models) checkpoints.emplace_back(m);

    std::vector<rasr::io::DistanceHead> heads;
    for (const auto& c : checkpoints) {
      heads.push_back(rasr::io::load_distance_head(c));
      const auto& h = heads.back();
      std::cerr << fmt::format("rasr-heads: {} -> {} ({}, {} features)\n", c.string(),
                               rasr::io::head_output_file(h.name()), h.family(), h.input_dim());
    }
    std::vector<fs::path> feature_paths(features.begin(), features.end());

    rasr::batch::HeadRunOptions options;
    options.threads = threads;
    options.block_rows = block_rows;
    options.limit = limit;
    options.progress = !quiet;
    const auto report = rasr::batch::run_heads(heads, feature_paths, out_dir, options);

    std::string outputs;
    for (std::size_t i = 0; i < report.outputs.size(); ++i) {
      outputs += fmt::format("{}\"{}\"", i ? ", " : "", report.outputs[i].string());
    }
    std::cout << fmt::format(
        "{{\n  \"rows\": {},\n  \"heads\": {},\n  \"seconds\": {:.3f},\n  \"read_seconds\": {:.3f},\n"
        "  \"parse_seconds\": {:.3f},\n  \"eval_seconds\": {:.3f},\n  \"rows_per_second\": {:.0f},\n"
        "  \"kernel\": \"{}\",\n  \"outputs\": [{}]\n}}\n",
        report.rows, heads.size(), report.seconds, report.read_seconds, report.parse_seconds, report.eval_seconds,
        report.seconds > 0 ? static_cast<double>(report.rows) / report.seconds : 0.0,
        rasr::heads::kernel_name(rasr::heads::active_kernel()), outputs);
    return 0;
  });
}

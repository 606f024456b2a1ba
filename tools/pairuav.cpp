// rasr-pairuav: a PairUAV split to the challenge submission (result.zip) in one command.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/backbone.hpp"
#include "rasr/error.hpp"
#include "rasr/pipeline/split_job.hpp"

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  namespace fs = std::filesystem;
  CLI::App app{
      "rasr-pairuav: a PairUAV split (or a manifest CSV of pairs) to the challenge submission,\n"
      "OUT/result.zip, in one command.\n\n"
      "Stages (--stage, default all):\n"
      "  extract    MASt3R in both directions per pair (encoder outputs cached per image, one\n"
      "             symmetric forward for (a, b) and (b, a)), the 422-value descriptor and the\n"
      "             geometric heading: OUT/features.csv, OUT/heading_predictions.csv\n"
      "  heads      the four distance heads: OUT/heads/distance_head_<name>.csv (and, with a ridge\n"
      "             heading model, OUT/heading_predictions.csv)\n"
      "  calibrate  stacker, regime calibrator, heading transform, self-pair rule: OUT/result.txt,\n"
      "             OUT/result.zip (also distance_col.csv, heading_col.csv)\n"
      "Every run writes OUT/summary.json (rows, self-pairs, invalid rows, seconds per stage) and\n"
      "prints it. Progress (rate, ETA) goes to stderr when it is a terminal, or always with\n"
      "RASR_PROGRESS=1.\n\n"
      "Rerunning the same command continues: a stage whose outputs are complete (and newer than\n"
      "their inputs) is skipped, and an interrupted extraction resumes from its .partial files,\n"
      "losing at most --flush-every pairs.\n\n"
      "Failed pairs (missing or unreadable image, bad JSON) are reported by manifest_index and\n"
      "listed in OUT/invalid_rows.csv; while there are any the calibrate stage refuses to package\n"
      "a submission (their distances would be guesses from zero features) unless --allow-invalid.\n\n"
      "Models (--models DIR, found as rasr-run finds them): a MASt3R checkpoint (model.safetensors +\n"
      "config.json, or a single *.pth, in DIR or DIR/mast3r), the heads distance_head_*.pt (else all\n"
      "*.pt) in the calibration's order, lastmeter_config.json and heading_transform.json (default:\n"
      "the bundled release); the heading is geometric unless --heading-model is given. Each\n"
      "can also be given on its own (--backbone, --heads, --calibration, --heading-transform,\n"
      "--heading-model).\n\n"
      "On a Slurm cluster (scripts/slurm/): one array task per shard runs\n"
      "  rasr-pairuav --stage extract --num-shards K --shard-id I ... --out OUT\n"
      "writing OUT/shards/features_I.csv, heading_predictions_I.csv and summary_I.json (shards keep\n"
      "a scene's pairs together); then one job merges and finishes:\n"
      "  rasr-merge --out OUT/features.csv OUT/shards/features_*.csv\n"
      "  rasr-merge --out OUT/heading_predictions.csv OUT/shards/heading_predictions_*.csv\n"
      "  rasr-pairuav --stage heads,calibrate --models DIR --out OUT\n\n"
      "Examples:\n"
      "  rasr-pairuav --data-root /data/uavm --split test --models models/ --out out/\n"
      "  rasr-pairuav --manifest test_pairs.csv --image-root /data/uavm/test_tour --models models/ --out out/\n"};
  rasr::pipeline::SplitJobOptions o;
  std::string stages = "all", data_root, manifest, image_root;
  std::vector<std::string> heads;
  std::string models_dir, backbone, config, heading_transform, heading_model, out;
  bool no_reuse = false, quiet = false;
  std::optional<std::size_t> expected_rows, expected_self_pairs;
  bool no_expected_counts = false;
  auto* root_opt = app.add_option("--data-root", data_root, "folder holding the PairUAV split folders")
                       ->check(CLI::ExistingDirectory);
  app.add_option("--split", o.split, "which split to walk under --data-root")
      ->check(CLI::IsMember({"train", "test"}))
      ->capture_default_str();
  auto* manifest_opt =
      app.add_option("--manifest", manifest,
                     "pair table CSV (manifest_index, scene_id, pair_id, json_rel_path, image_a, image_b, heading_num, "
                     "range_num) instead of walking --data-root")
          ->check(CLI::ExistingFile);
  app.add_option("--image-root", image_root, "image folder (default: <split>_tour beside the split folder)");
  app.add_option("--models", models_dir, "folder with the MASt3R checkpoint and the heads (see above)")
      ->check(CLI::ExistingDirectory);
  app.add_option("--backbone", backbone, "MASt3R checkpoint: .pth, .safetensors or a Hugging Face folder");
  app.add_option("--heads", heads, "distance head checkpoints, in the calibration's order (a b c d)")->expected(1, -1);
  app.add_option("--calibration", config, "calibration config (default: DIR's or the release lastmeter_config.json)");
  app.add_option("--heading-transform", heading_transform, "heading transform (default: DIR's or the release's)");
  app.add_option("--heading-model", heading_model, "ridge heading baseline JSON instead of the geometric heading");
  app.add_option("--out", out, "job folder: every output and the resumable state")->required();
  app.add_option("--stage", stages, "stages to run: extract, heads, calibrate (comma-separated) or all")
      ->capture_default_str();
  app.add_option("--num-shards", o.num_shards, "extract only shard --shard-id of this many (with --stage extract)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--shard-id", o.shard_id, "the shard to extract, 0-based")->capture_default_str();
  rasr::cli::BackboneFlags backbone_flags;
  rasr::cli::add_backbone_options(app, backbone_flags);
  rasr::cli::add_geometric_options(app, o.models.geometric);  // the camera mount of the geometric heading
  app.add_option("--image-size", o.models.image_size, "working size: the long side after resizing")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--threads", o.models.threads, "threads (0 = all cores)")->capture_default_str();
  app.add_option("--cache-mb", o.cache_mb, "memory bound of the per-image encoder cache")->capture_default_str();
  app.add_flag("--no-reuse", no_reuse, "one full forward per pair (same bits, slower; for checking)");
  app.add_option("--flush-every", o.flush_every, "pairs per block written to disk (a kill loses at most one)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--allow-invalid", o.allow_invalid, "package a submission even with failed pairs (they are counted)");
  app.add_option("--expected-rows", expected_rows, "fail unless the split has exactly this many rows");
  app.add_option("--expected-self-pairs", expected_self_pairs,
                 "fail unless exactly this many rows are self-pairs (the official test split: 51354)");
  app.add_flag("--no-expected-counts", no_expected_counts,
               "no default counts (tables of 1,000,000 rows or more are otherwise taken as the official test split: "
               "2773116 rows, 51354 self-pairs)");
  app.add_flag("--quiet", quiet, "no progress on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-pairuav", argc, argv)) return *rc;

  return rasr::cli::guarded("rasr-pairuav", [&] {
    o.stages = rasr::pipeline::SplitStages::parse(stages);
    if (o.stages.extract && root_opt->count() + manifest_opt->count() == 0) {
      throw rasr::InvalidArgument("the extract stage needs --data-root (with --split) or --manifest (see --help)");
    }
    if (!data_root.empty()) o.data_root = data_root;
    if (!manifest.empty()) o.manifest = fs::path(manifest);
    if (!image_root.empty()) o.image_root = fs::path(image_root);
    o.models.models_dir = models_dir;
    o.models.backbone = backbone;
    o.models.backbone_options = backbone_flags.options();
    o.models.heads.assign(heads.begin(), heads.end());
    o.models.calibration = config;
    o.models.heading_transform = heading_transform;
    o.models.heading_model = heading_model;
    o.out = out;
    o.reuse = !no_reuse;
    o.expected_rows = expected_rows;
    o.expected_self_pairs = expected_self_pairs;
    o.official_counts = !no_expected_counts;
    o.progress = !quiet;
    const auto summary = rasr::pipeline::run_split_job(o);
    std::cout << summary.to_json();
    if (!quiet && summary.stages.back().ran) std::cerr << "rasr-pairuav: wrote " << summary.files.result_zip.string() << "\n";
    return 0;
  });
}

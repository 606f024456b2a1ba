#pragma once
// Extraction of a PairUAV split: the per-pair feature table (backbone + 422-value descriptor)
// and, optionally, the geometric heading of every pair, in manifest order.
//
//   rasr::pipeline::ExtractOptions options;
//   options.data_root = "/data/uavm";  options.split = "test";
//   options.checkpoint = "MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth";
//   options.out = "test_features.csv";  options.heading_out = "heading_predictions.csv";
//   rasr::pipeline::ExtractSummary s = rasr::pipeline::extract(options);
//
// This is what rasr-extract and the extraction stage of rasr-pairuav run. Linking it pulls in
// rasr::backbone (LibTorch) through the compiled component rasr::pipeline.
//
// Reuse (options.reuse): encoder outputs are cached per image in an LRU keyed by
// "<resolved image path>@<image_size>" and bounded by cache_mb (an entry is the encoder tokens
// and their decoder projection: 5.25 MiB for a 512x384 image with the released model), and the
// rows of a scene are grouped by unordered pair {a, b}: both directions are decoded once
// (Mast3r::decode, batch 1) and serve (a, b), (b, a) and any repeats. The computation is the
// canonical one of Mast3r::forward_pair, so every row is bit-identical to reuse = false; only
// pair_wall_seconds differs (with reuse: the backbone seconds of the pair's group, encoder
// misses included, shared equally among the rows it served). A pair whose images cannot be
// loaded or have different working sizes takes the per-pair path, so its failure_reason is the
// same as without reuse; a self-pair is computed like any pair (one direction serves both).
//
// Order: scenes are processed one at a time in order of first appearance, groups tile by tile
// so that the cache holds the images in use; rows are written in manifest order. A row finished
// ahead of the rows before it waits in "<out>.pending" (appended and synced with every block),
// so a crash loses at most one block of flush_every rows and resume takes the waiting rows back.
//
// Shards keep each scene whole: scenes in order of first appearance; a scene with n rows, c
// rows before it, of T in all, goes to shard floor((c + n/2) * num_shards / T)
// (rasr::io::scene_shard_rows): contiguous runs of scenes balanced by pair count, a pure
// function of the pair list. With more shards than scenes some shards are empty. With
// num_shards > 1 each table written gets its identity beside it ("<table>.shard.json":
// rasr/io/shard_identity.hpp), by which rasr-merge refuses a missing, duplicate or foreign shard.
//
// heading_out: heading_predictions.csv with the metadata columns manifest_index, scene_id,
// pair_id, json_rel_path, image_a, image_b, then heading_pred and distance_geo (the pose fit's
// signed geometric distance, rasr/heading_estimators.hpp), the values rasr-heading geometric
// computes from rasr-backbone --out output of the pair; "nan" for a failed pair or a failed
// fit (counted in heading_failed). It resumes and stays in manifest order like the table.
//
// A pair's features are rasr::pair_features of its outputs (rasr/pair_features.hpp), the
// function rasr::Navigator calls too.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/log.hpp"

namespace rasr::pipeline {

struct ExtractOptions {
  // Where the pairs come from: a manifest CSV (the pair table: manifest_index, scene_id,
  // pair_id, json_rel_path, image_a, image_b, heading_num, range_num) or the JSON walk of
  // <data_root>/<split>. Images resolve under image_root (default <split>_tour beside the split).
  std::filesystem::path data_root;
  std::string split = "train";
  std::optional<std::filesystem::path> manifest;
  std::optional<std::filesystem::path> image_root;

  std::filesystem::path checkpoint;  // MASt3R weights (ignored when a model is passed in)
  backbone::Options backbone;  // precision and DPT convolutions of the loaded checkpoint
  std::filesystem::path out;         // the feature table (CSV)
  // heading_predictions.csv of the geometric heading (with distance_geo); empty: not written.
  std::optional<std::filesystem::path> heading_out;
  heading::GeometricOptions geometric;

  int image_size = 512;
  long long num_shards = 1, shard_id = 0;  // shards keep a scene's pairs together
  std::size_t flush_every = 100;           // rows per block written to disk
  std::size_t limit = 0;                   // at most this many rows of the shard (0: all)
  bool resume = false;

  bool reuse = true;             // encoder cache + one symmetric forward per unordered pair
  std::size_t cache_mb = 2048;   // bound of the encoder cache (LRU)
  int threads = 0;               // LibTorch threads, 0: all cores
  unsigned descriptor_threads = 1;
  bool progress = true;          // rate and ETA lines to `log`
  std::string progress_label = "rasr-extract";
  LogSink log;                   // progress, failed pairs; empty: rasr::io::log_sink()
};

struct ExtractSummary {
  std::size_t total_pairs = 0;   // in the manifest / split
  std::size_t shard_rows = 0;    // rows of this shard
  std::size_t already = 0;       // rows found in the table when resuming
  std::size_t written = 0;       // rows written by this run
  std::size_t valid = 0, failed = 0, self_pairs = 0;  // of the rows written by this run
  std::vector<std::size_t> failed_indices;  // manifest_index of each failed row of this run (ascending)
  std::size_t encoder_runs = 0, encoder_cache_hits = 0;
  std::size_t direction_runs = 0;           // decoder + head passes (one direction each)
  std::size_t cache_peak_bytes = 0;
  std::size_t heading_failed = 0;           // valid rows whose geometric fit failed (heading_pred nan)
  double seconds = 0;
  std::size_t peak_rss_bytes = 0;           // the process's at the end (rasr::io::peak_rss_bytes)
};

// Runs the extraction. `model`, when given, is used instead of loading options.checkpoint.
// Throws rasr::Error subclasses for unusable inputs (naming the file, row or key); a pair that
// fails (missing or unreadable image, bad JSON) becomes an is_valid=False row instead.
ExtractSummary extract(const ExtractOptions& options, const backbone::Mast3r* model = nullptr);

}  // namespace rasr::pipeline

// rasr-extract: the per-pair feature table of a PairUAV split (backbone + 422-value descriptor),
// and optionally the geometric heading; a front end of rasr::pipeline::extract.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>

#include "cli/tool.hpp"
#include "rasr/backbone.hpp"
#include "rasr/pipeline/extract.hpp"

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  CLI::App app{
      "rasr-extract: the feature table of a PairUAV split, one row per pair.\n\n"
      "The pairs come from --manifest (a CSV with the pair-table columns manifest_index, scene_id,\n"
      "pair_id, json_rel_path, image_a, image_b, heading_num, range_num; its row order is the\n"
      "output order), or from walking <data-root>/<split>/<scene>/<pair>.json (also under PairUAV/\n"
      "or pairUAV/), each with image_a, image_b, heading_num and range_num, in the challenge's\n"
      "order (scene, then file; manifest_index is the position in it). Images are looked up under\n"
      "<split>_tour/ beside the split folder (or --image-root) by their relative path, then by\n"
      "name, then with another extension (.jpeg, .jpg, .png, .webp). Each pair is preprocessed\n"
      "(long side to --image-size, Pillow-compatible), run through the MASt3R backbone in both\n"
      "directions, and reduced to the 422-value descriptor.\n\n"
      "Reuse (default; --no-reuse turns it off): encoder outputs are kept per image in an LRU\n"
      "keyed by the resolved image path and --image-size, bounded by --cache-mb, and one decoder\n"
      "pass per direction of an unordered pair {a, b} serves both rows (a, b) and (b, a). Every row\n"
      "is bit-identical to the per-pair path; only pair_wall_seconds differs (with reuse it is the\n"
      "backbone time of the pair's group shared among the rows it served). Work is scheduled scene\n"
      "by scene to maximise reuse; rows are still written in manifest order.\n\n"
      "Output columns: manifest_index, scene_id, pair_id, json_rel_path, image_a, image_b,\n"
      "heading_num, range_num, is_valid, failure_reason, pair_wall_seconds, then the 422 features\n"
      "(the input rasr-heads expects). A pair that fails (missing image, unreadable file, bad\n"
      "JSON) gets is_valid=False and a failure_reason, and the run goes on. --heading-out also\n"
      "writes heading_predictions.csv (manifest_index, scene_id, pair_id, json_rel_path, image_a,\n"
      "image_b, heading_pred, distance_geo) with the geometric heading and the pose fit's signed\n"
      "distance (metres, uncalibrated) of each pair, the values rasr-heading geometric gives on\n"
      "rasr-backbone --out output (nan for a failed pair), without any dump.\n\n"
      "Rows are written to <out>.partial in blocks of --flush-every pairs and renamed to <out> when\n"
      "the run completes; rows finished ahead of manifest order wait in <out>.pending, synced with\n"
      "each block. After a crash, rerun with --resume to continue where it stopped.\n\n"
      "Shards (--num-shards/--shard-id, each shard its own --out) keep every scene whole: scenes\n"
      "are taken in order of first appearance, and a scene goes to the shard whose equal share of\n"
      "rows holds the scene's middle row, i.e. shard floor((rows before the scene + rows of the\n"
      "scene / 2) * num_shards / total rows). Shards are contiguous runs of scenes balanced by pair\n"
      "count, a pure function of the pair list; with more shards than scenes some are empty.\n"
      "rasr-merge joins the shard tables.\n"
      "Progress (rate, ETA) goes to stderr when it is a terminal, or always with RASR_PROGRESS=1.\n\n"
      "Example:\n"
      "  rasr-extract --data-root /data/uavm --split test \\\n"
      "      --backbone MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth --out test_features.csv \\\n"
      "      --heading-out heading_predictions.csv"};
  rasr::pipeline::ExtractOptions o;
  bool no_reuse = false;
  app.add_option("--data-root", o.data_root, "folder holding the PairUAV split folders (needed without --manifest)");
  app.add_option("--split", o.split, "which split to walk")
      ->check(CLI::IsMember({"train", "test"}))
      ->capture_default_str();
  app.add_option("--manifest", o.manifest, "pair manifest CSV, instead of walking the JSON files");
  app.add_option("--backbone", o.checkpoint,
                 "MASt3R weights: the original .pth, or a Hugging Face folder / .safetensors")
      ->required();
  app.add_option("--out", o.out, "feature table to write (CSV)")->required();
  app.add_option("--heading-out", o.heading_out, "also write the geometric heading here (heading_predictions.csv)");
  app.add_option("--image-root", o.image_root, "image folder, instead of <split>_tour beside the split");
  rasr::cli::add_geometric_options(app, o.geometric);  // the camera mount of the geometric heading
  app.add_option("--image-size", o.image_size, "working size: the long side after resizing")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--num-shards", o.num_shards, "split the pairs into this many shards of whole scenes")
      ->capture_default_str();
  app.add_option("--shard-id", o.shard_id, "the shard this run processes, 0-based")->capture_default_str();
  app.add_flag("--resume", o.resume, "continue <out>.partial (or <out>), skipping the pairs already in it");
  app.add_option("--flush-every", o.flush_every, "pairs per block written to disk (a crash loses at most one)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--limit", o.limit, "process at most this many pairs of the shard (0 = all)")
      ->capture_default_str();
  app.add_flag("--no-reuse", no_reuse, "run every pair through the whole backbone (no cache, no symmetric reuse)");
  app.add_option("--cache-mb", o.cache_mb,
                 "encoder cache bound in MiB; one 512x384 image takes 5.25 MiB with the released model,\n"
                 "so the default holds about 390 images, more than a PairUAV scene")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "LibTorch threads (0 = all cores)")->capture_default_str();
  rasr::cli::BackboneFlags backbone_flags;
  rasr::cli::add_backbone_options(app, backbone_flags);
  app.add_option("--descriptor-threads", o.descriptor_threads, "threads of the descriptor reduction")
      ->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-extract", argc, argv)) return *rc;
  o.reuse = !no_reuse;
  o.backbone = backbone_flags.options();
  o.progress = !quiet;

  return rasr::cli::guarded("rasr-extract", [&] {
    if (!o.manifest && o.data_root.empty()) throw CLI::RequiredError("--data-root (or --manifest)");
    const rasr::pipeline::ExtractSummary s = rasr::pipeline::extract(o);
    std::fprintf(stderr,
                 "rasr-extract: wrote %s: %zu valid, %zu failed, %zu self-pairs, %zu already there; "
                 "%zu encoder runs, %zu cache hits, %zu decoder passes, cache peak %.1f MiB, peak RSS %.0f MiB, %.1f s\n",
                 o.out.c_str(), s.valid, s.failed, s.self_pairs, s.already, s.encoder_runs, s.encoder_cache_hits,
                 s.direction_runs, s.cache_peak_bytes / 1048576.0, s.peak_rss_bytes / 1048576.0, s.seconds);
    return 0;
  });
}

// rasr-extract: the per-pair feature table of a PairUAV split (backbone + 422-value descriptor).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/preprocess.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// "<stage>:<error kind>:<first line of the message>", the reference's failure_reason form.
std::string failure(const char* stage, const std::exception& e) {
  const char* kind = "Error";
  if (dynamic_cast<const rasr::InputError*>(&e)) kind = "InputError";
  else if (dynamic_cast<const rasr::FormatError*>(&e)) kind = "FormatError";
  else if (dynamic_cast<const rasr::ConfigError*>(&e)) kind = "ConfigError";
  else if (dynamic_cast<const rasr::InvalidArgument*>(&e)) kind = "InvalidArgument";
  else if (!dynamic_cast<const rasr::Error*>(&e)) kind = "RuntimeError";
  std::string message = e.what();
  message = message.substr(0, message.find('\n'));
  return fmt::format("{}:{}:{}", stage, kind, message);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-extract: the feature table of a PairUAV split, one row per pair.\n\n"
      "Walks <data-root>/<split>/<scene>/<pair>.json (also under PairUAV/ or pairUAV/), each with\n"
      "image_a, image_b, heading_num and range_num, in the challenge's order (scene, then file;\n"
      "manifest_index is the position in it). Images are looked up under <split>_tour/ beside the\n"
      "split folder by their relative path, then by name, then with another extension (.jpeg,\n"
      ".jpg, .png, .webp). Each pair is preprocessed (long side to --image-size, Pillow-compatible),\n"
      "run through the MASt3R backbone in both directions, and reduced to the 422-value descriptor.\n\n"
      "Output columns: manifest_index, scene_id, pair_id, json_rel_path, image_a, image_b,\n"
      "heading_num, range_num, is_valid, failure_reason, pair_wall_seconds, then the 422 features\n"
      "(the input rasr-heads expects). A pair that fails (missing image, unreadable file, bad\n"
      "JSON) gets is_valid=False and a failure_reason, and the run goes on.\n\n"
      "Rows are written to <out>.partial in blocks of --flush-every pairs and renamed to <out> when\n"
      "the run completes; after a crash, rerun with --resume to continue where it stopped. Split a\n"
      "large split over machines with --num-shards/--shard-id (each shard its own --out).\n"
      "Progress (rate, ETA) goes to stderr when it is a terminal, or always with RASR_PROGRESS=1.\n\n"
      "Example:\n"
      "  rasr-extract --data-root /data/uavm --split test \\\n"
      "      --checkpoint MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth --out test_features.csv"};
  fs::path data_root, checkpoint, out;
  std::optional<fs::path> image_root;
  std::string split = "train";
  int image_size = 512;
  long long num_shards = 1, shard_id = 0;
  std::size_t flush_every = 100, limit = 0;
  bool resume = false;
  int torch_threads = 0;
  unsigned descriptor_threads = 1;
  app.add_option("--data-root", data_root, "folder holding the PairUAV split folders")->required();
  app.add_option("--split", split, "which split to walk")
      ->check(CLI::IsMember({"train", "test"}))
      ->capture_default_str();
  app.add_option("--checkpoint", checkpoint,
                 "MASt3R weights: the original .pth, or a Hugging Face folder / .safetensors")
      ->required();
  app.add_option("--out", out, "feature table to write (CSV)")->required();
  app.add_option("--image-root", image_root, "image folder, instead of <split>_tour beside the split");
  app.add_option("--image-size", image_size, "working size: the long side after resizing")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--num-shards", num_shards, "split the pairs into this many contiguous shards")
      ->capture_default_str();
  app.add_option("--shard-id", shard_id, "the shard this run processes, 0-based")->capture_default_str();
  app.add_flag("--resume", resume, "continue <out>.partial (or <out>), skipping the pairs already in it");
  app.add_option("--flush-every", flush_every, "pairs per block written to disk (a crash loses at most one)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--limit", limit, "process at most this many pairs of the shard (0 = all)")
      ->capture_default_str();
  app.add_option("--threads", torch_threads, "LibTorch threads (0 = all cores)")->capture_default_str();
  app.add_option("--descriptor-threads", descriptor_threads, "threads of the descriptor reduction")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    const rasr::io::DatasetLayout layout = rasr::io::find_layout(data_root, split, image_root);
    const std::vector<rasr::io::PairFile> pairs = rasr::io::list_pairs(layout.split_root);
    rasr::io::ShardRange range = rasr::io::shard_range(pairs.size(), shard_id, num_shards);
    if (limit && range.end - range.begin > limit) range.end = range.begin + limit;

    // The model first: a bad checkpoint fails before any output is touched.
    rasr::backbone::set_threads(torch_threads);
    const rasr::backbone::Mast3r model = rasr::backbone::Mast3r::load(checkpoint);
    const auto& names = rasr::descriptor::feature_names();
    rasr::io::FeatureTableWriter writer(out, std::vector<std::string>(names.begin(), names.end()), resume);
    std::size_t todo = 0;
    for (std::size_t i = range.begin; i < range.end; ++i) todo += writer.has(i) ? 0 : 1;
    std::fprintf(stderr, "rasr-extract: %zu pairs in %s, shard %lld/%lld = rows [%zu, %zu), %zu to do\n",
                 pairs.size(), layout.split_root.c_str(), shard_id, num_shards, range.begin, range.end,
                 todo);

    rasr::image::PreprocessOptions prep;
    prep.size = image_size;
    prep.patch_size = model.config().patch_size;
    rasr::descriptor::Workspace workspace;

    rasr::io::Progress progress("rasr-extract", todo, "pairs");
    std::size_t done = 0, valid = 0, failed = 0;
    for (std::size_t i = range.begin; i < range.end; ++i) {
      const rasr::io::PairFile& pair = pairs[i];
      if (writer.has(pair.manifest_index)) continue;
      rasr::io::FeatureRow row;
      row.manifest_index = pair.manifest_index;
      row.scene_id = pair.scene_id;
      row.pair_id = pair.pair_id;
      row.json_rel_path = pair.json_rel_path;
      const char* stage = "record";
      try {
        const rasr::io::PairLabels labels = rasr::io::read_pair_json(pair.json_path);
        row.image_a = labels.image_a;
        row.image_b = labels.image_b;
        row.heading_num = labels.heading_num;
        row.range_num = labels.range_num;
        const fs::path path_a = rasr::io::require_image(layout.image_root, labels.image_a);
        const fs::path path_b = rasr::io::require_image(layout.image_root, labels.image_b);
        stage = "prepare";
        const rasr::Array<float> input_a = rasr::image::load_image(path_a, prep);
        const rasr::Array<float> input_b = rasr::image::load_image(path_b, prep);
        stage = "forward";
        const auto start = Clock::now();
        const rasr::backbone::PairOutputs o = model.forward_pair(input_a, input_b);
        row.pair_wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
        stage = "stats";
        const rasr::descriptor::Descriptor d = rasr::descriptor::compute(
            rasr::descriptor::pair_maps(o.pred1_pts3d, o.pred2_pts3d_in_other_view, o.pred1_conf,
                                        o.pred2_conf, o.pred1_desc, o.pred2_desc),
            {descriptor_threads}, workspace);
        row.features.assign(d.begin(), d.end());
        row.is_valid = true;
        ++valid;
      } catch (const std::exception& e) {
        row.is_valid = false;
        row.features.clear();
        row.failure_reason = failure(stage, e);
        ++failed;
        std::fprintf(stderr, "rasr-extract: %s: %s\n", pair.json_rel_path.c_str(), row.failure_reason.c_str());
      }
      writer.add(row);
      if (writer.pending() >= flush_every) writer.flush();
      progress.update(++done);
    }
    writer.commit();
    progress.finish();
    std::fprintf(stderr, "rasr-extract: wrote %s: %zu valid, %zu failed, %zu already there\n",
                 out.c_str(), valid, failed, writer.existing().size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rasr-extract: error: %s\n", e.what());
    return 1;
  }
}

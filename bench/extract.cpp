// rasr-bench-extract: the cost per pair of rasr-extract with and without reuse (encoder cache +
// one symmetric forward per unordered pair), released architecture with random weights.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli/tool.hpp"
#include "rasr/backbone.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/io/output_file.hpp"
#include "rasr/pipeline/extract.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  CLI::App app{
      "rasr-bench-extract: seconds per pair of rasr-extract's loop on a synthetic scene of --images\n"
      "views (random 512x384 images) and all N(N-1) ordered pairs between them, with the released\n"
      "MASt3R architecture (random weights), image loading and the descriptor included.\n\n"
      "The per-pair path (--no-reuse) is timed on the first --plain-pairs pairs only (every pair\n"
      "costs the same there); the reuse path on all pairs. A warm-up forward runs first. The last\n"
      "line is `per_pair_seconds_plain=<s> per_pair_seconds_reuse=<s> reuse_ratio=<r>\n"
      "cache_peak_mib=<MiB>`. The analytic ideal at N = 8 is about 0.36 (the encoder is a third of\n"
      "a pair's FLOPs, and is paid once per image; the decoders once per unordered pair).\n\n"
      "--dpt-conv picks the DPT heads' 3x3 convolutions (winograd4, the default; winograd2; direct).\n\n"
      "Example:\n"
      "  rasr-bench-extract --images 8 --threads 2\n"
      "  rasr-bench-extract --images 8 --threads 2 --dpt-conv direct\n"};
  int images = 8, threads = 0, image_size = 512;
  std::size_t plain_pairs = 2, cache_mb = 2048;
  app.add_option("--images", images, "views in the scene")->check(CLI::Range(2, 64))->capture_default_str();
  app.add_option("--plain-pairs", plain_pairs, "pairs timed on the per-pair path")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--image-size", image_size, "image width; height is 3/4 of it (multiples of 16)")
      ->capture_default_str();
  app.add_option("--cache-mb", cache_mb, "encoder cache bound")->capture_default_str();
  app.add_option("--threads", threads, "LibTorch threads (default: all cores)");
  std::string dpt_conv = "winograd4";
  app.add_option("--dpt-conv", dpt_conv, "winograd4, winograd2 or direct")
      ->check(CLI::IsMember({"winograd4", "winograd2", "direct"}))
      ->capture_default_str();
  std::string precision = "fp32";
  app.add_option("--precision", precision, "fp32 or bf16")->check(CLI::IsMember({"fp32", "bf16"}))->capture_default_str();
  if (auto rc = rasr::cli::parse(app, "rasr-bench-extract", argc, argv)) return *rc;

  const fs::path root = fs::temp_directory_path() / ("rasr_bench_extract_" + std::to_string(::getpid()));
  try {
    fs::remove_all(root);
    const int height = image_size * 3 / 4;
    cv::RNG rng(1);
    for (int i = 0; i < images; ++i) {
      cv::Mat view(height, image_size, CV_8UC3);
      rng.fill(view, cv::RNG::UNIFORM, 0, 256);
      fs::create_directories(root / "train_tour" / "scene");
      const fs::path file = root / "train_tour" / "scene" / fmt::format("v{}.png", i);
      std::vector<unsigned char> png;
      if (!cv::imencode(".png", view, png)) throw rasr::DependencyError(file.string() + ": OpenCV cannot encode it as PNG");
      rasr::io::write_file(file, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
    }
    std::size_t pairs = 0;
    fs::create_directories(root / "train" / "scene");
    for (int a = 0; a < images; ++a)
      for (int b = 0; b < images; ++b) {
        if (a == b) continue;
        rasr::io::write_json_file(root / "train" / "scene" / fmt::format("{:05d}.json", pairs++),
                                  {{"image_a", fmt::format("scene/v{}.png", a)}, {"image_b", fmt::format("scene/v{}.png", b)}});
      }

    rasr::backbone::set_threads(threads);
    rasr::backbone::Mast3rConfig config = rasr::backbone::Mast3rConfig::released();
    config.dpt_winograd_tile = rasr::backbone::parse_dpt_conv(dpt_conv);
    config.precision = rasr::backbone::parse_precision(precision);
    const rasr::backbone::Mast3r model = rasr::backbone::Mast3r::random(config);
    std::fprintf(stderr, "rasr-bench-extract: %d views, %zu ordered pairs at %dx%d, %d threads, DPT convolutions %s, %s\n",
                 images, pairs, image_size, height, rasr::backbone::threads(), dpt_conv.c_str(), precision.c_str());
    {
      const xt::xtensor<float, 4> warm = xt::zeros<float>({1, 3, height, image_size});
      model.forward_pair(warm, warm);
    }

    rasr::pipeline::ExtractOptions o;
    o.data_root = root;
    o.image_size = image_size;
    o.threads = threads;  // the call's own count (0: all cores)
    o.cache_mb = cache_mb;
    o.progress_label = "rasr-bench-extract";
    o.out = root / "plain.csv";
    o.reuse = false;
    o.limit = std::min(plain_pairs, pairs);
    const rasr::pipeline::ExtractSummary plain = rasr::pipeline::extract(o, &model);
    const double per_plain = plain.seconds / static_cast<double>(plain.written);
    std::fprintf(stderr, "rasr-bench-extract: per-pair path: %zu of %zu pairs in %.1f s\n", plain.written, pairs,
                 plain.seconds);

    o.out = root / "reuse.csv";
    o.reuse = true;
    o.limit = 0;
    const rasr::pipeline::ExtractSummary reuse = rasr::pipeline::extract(o, &model);
    const double per_reuse = reuse.seconds / static_cast<double>(reuse.written);
    std::fprintf(stderr,
                 "rasr-bench-extract: reuse: %zu pairs in %.1f s; %zu encoder runs, %zu cache hits, %zu decoder "
                 "passes\n",
                 reuse.written, reuse.seconds, reuse.encoder_runs, reuse.encoder_cache_hits, reuse.direction_runs);
    std::printf("per_pair_seconds_plain=%.3f per_pair_seconds_reuse=%.3f reuse_ratio=%.3f cache_peak_mib=%.1f "
                "(plain timed on %zu of %zu pairs)\n",
                per_plain, per_reuse, per_reuse / per_plain, reuse.cache_peak_bytes / 1048576.0, plain.written,
                pairs);
    fs::remove_all(root);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rasr-bench-extract: error: %s\n", e.what());
    std::error_code ec;
    fs::remove_all(root, ec);
    return 1;
  }
}

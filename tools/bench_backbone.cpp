// rasr-bench-backbone: times the symmetric MASt3R pair forward and compares the achieved FLOP rate
// with the machine's fp32 matmul rate.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "rasr/array.hpp"
#include "rasr/backbone.hpp"
#include "rasr/error.hpp"

namespace {

using Clock = std::chrono::steady_clock;

rasr::Array<float> random_image(int height, int width, std::uint32_t seed) {
  rasr::Array<float> image({1, 3, height, width});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  for (float& v : image.data) v = dist(rng);
  return image;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-bench-backbone: time the symmetric MASt3R forward on one pair (both directions, one\n"
      "batch) after a warm-up run.\n\n"
      "Without --checkpoint the released configuration (ViT-L/16 encoder 1024/24/16, ViT-B decoder\n"
      "768/12/12, DPT 256 with layers 96/192/384/768, local features 24 + conf) is built with\n"
      "random weights. Images are random, --image-size wide and 3/4 of that high (512 -> 512x384).\n"
      "The last line is `seconds_per_pair=<s> gflops=<GFLOP/s>`, the FLOPs of every matmul and\n"
      "convolution counted analytically; the fp32 rate of a large matmul (torch::mm and the oneDNN\n"
      "path the linears use) is printed for scale.\n\n"
      "Example:\n"
      "  rasr-bench-backbone --threads 2 --runs 1\n"};
  std::string checkpoint;
  int image_size = 512, threads = 0, runs = 3, matmul_n = 2048;
  app.add_option("--checkpoint", checkpoint, "load this checkpoint instead of random weights")
      ->check(CLI::ExistingPath);
  app.add_option("--image-size", image_size, "image width; height is 3/4 of it (multiples of 16)")
      ->capture_default_str();
  app.add_option("--threads", threads, "LibTorch threads (default: all cores)");
  app.add_option("--runs", runs, "timed runs after the warm-up; the median is reported")->capture_default_str();
  app.add_option("--matmul-size", matmul_n, "n of the n x n x n peak-rate matmul (0 skips it)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  try {
    rasr::backbone::set_threads(threads);
    const auto t_load = Clock::now();
    const rasr::backbone::Mast3r model = checkpoint.empty()
                                             ? rasr::backbone::Mast3r::random(rasr::backbone::Mast3rConfig::released())
                                             : rasr::backbone::Mast3r::load(checkpoint);
    const int ps = model.config().patch_size;
    const int width = std::max(ps, image_size / ps * ps);
    const int height = std::max(ps, image_size * 3 / 4 / ps * ps);
    std::cout << model.config().summary() << "\n";
    std::cout << fmt::format("weights: {} (ready in {:.1f} s)\n", model.source(),
                             std::chrono::duration<double>(Clock::now() - t_load).count());
    std::cout << fmt::format("threads: {}, image: {}x{} (H x W), runs: {}\n", rasr::backbone::threads(), height,
                             width, runs);
    std::string blas = rasr::backbone::torch_config();
    for (const char* key : {"BLAS_INFO", "LAPACK_INFO", "USE_MKLDNN", "USE_OPENMP"}) {
      const auto at = blas.find(key);
      if (at != std::string::npos) std::cout << "torch: " << blas.substr(at, blas.find_first_of(",\n", at) - at) << "\n";
    }
    double peak = 0;
    if (matmul_n > 0) {
      const auto rates = rasr::backbone::measure_matmul_gflops(matmul_n, 3);
      peak = rates.best();
      std::cout << fmt::format("matmul_gflops: torch::mm {:.1f}, oneDNN {:.1f} (fp32, {}^3)\n", rates.blas,
                               rates.onednn, matmul_n);
      std::cout << fmt::format("matmul_peak_gflops={:.1f}\n", peak);
    }
    const double gflop = model.config().pair_gflop(height, width);
    std::cout << fmt::format("work: {:.1f} GFLOP per pair (analytic)\n", gflop);

    const rasr::Array<float> a = random_image(height, width, 1), b = random_image(height, width, 2);
    auto time_once = [&] {
      const auto t0 = Clock::now();
      const auto out = model.forward_pair(a, b);
      (void)out;
      return std::chrono::duration<double>(Clock::now() - t0).count();
    };
    const double warm = time_once();
    std::cout << fmt::format("warm-up: {:.3f} s\n", warm);
    std::vector<double> times;
    for (int i = 0; i < std::max(1, runs); ++i) {
      times.push_back(time_once());
      std::cout << fmt::format("run {}: {:.3f} s\n", i + 1, times.back());
      std::cout.flush();
    }
    std::sort(times.begin(), times.end());
    const double median = times[times.size() / 2];
    const double rate = gflop / median;
    if (peak > 0) std::cout << fmt::format("share_of_matmul_peak={:.2f}\n", rate / peak);
    std::cout << fmt::format("seconds_per_pair={:.4f} gflops={:.1f}\n", median, rate);
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-backbone: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

// rasr-bench-descriptor: milliseconds per pair of the 422-value descriptor on synthetic backbone
// outputs of a production-size pair (512x384 by default), on 1 and 2 threads.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <memory>
#include <random>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/clock.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/parallel.hpp"

namespace rd = rasr::descriptor;

// CPU time of the whole process: on a shared, loaded machine wall time also counts waiting.
static double process_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int main(int argc, char** argv) {
  CLI::App app{
      "Times rasr::descriptor::compute on one synthetic pair of backbone outputs (point maps,\n"
      "confidences >= 1, unit-norm 24-d descriptors, a few non-finite values) and prints the\n"
      "median and best wall milliseconds per pair, and the median CPU milliseconds, for each\n"
      "thread count (on a loaded machine wall time includes waiting for a core)."};
  std::size_t width = 512, height = 384;
  int repeats = 15;
  std::vector<unsigned> threads = {1, 2};
  app.add_option("--width", width, "map width in pixels")->capture_default_str();
  app.add_option("--height", height, "map height in pixels")->capture_default_str();
  app.add_option("--repeats", repeats, "timed runs per thread count")->capture_default_str();
  app.add_option("--threads", threads, "thread counts to time")->capture_default_str();
  bool pool = false;
  app.add_flag("--pool", pool,
               "run on a rasr::WorkerPool kept across calls (as rasr::Navigator does) instead of threads started "
               "per call");
  if (auto rc = rasr::cli::parse(app, "rasr-bench-descriptor", argc, argv)) return *rc;

  const std::size_t n = width * height;
  std::mt19937 rng(2026);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> pts_a(3 * n), pts_b(3 * n), pts_b_in_a(3 * n), conf_a(n), conf_b(n),
      desc_a(24 * n), desc_b(24 * n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      const float depth = c == 2 ? 2.0f + 0.3f * normal(rng) : 0.8f * normal(rng);
      pts_a[3 * i + c] = depth;
      pts_b[3 * i + c] = depth + 0.1f * normal(rng);
      pts_b_in_a[3 * i + c] = depth + 0.3f + 0.05f * normal(rng);
    }
    conf_a[i] = 1.0f + std::exp(normal(rng));
    conf_b[i] = 1.0f + std::exp(normal(rng));
    for (std::vector<float>* desc : {&desc_a, &desc_b}) {
      float* d = desc->data() + 24 * i;
      float norm = 0;
      for (int c = 0; c < 24; ++c) norm += (d[c] = normal(rng)) * d[c];
      for (int c = 0; c < 24; ++c) d[c] /= std::sqrt(norm);
    }
  }
  pts_a[7] = std::nanf("");
  conf_b[11] = INFINITY;

  // The buffers are handed over as views (xt::adapt), as a caller holding its own would.
  const rd::PairMaps<float> maps{rd::map_view(pts_a.data(), height, width, 3),
                                 rd::map_view(pts_b.data(), height, width, 3),
                                 rd::map_view(pts_b_in_a.data(), height, width, 3),
                                 rd::map_view(conf_a.data(), height, width, 1),
                                 rd::map_view(conf_b.data(), height, width, 1),
                                 rd::map_view(desc_a.data(), height, width, 24),
                                 rd::map_view(desc_b.data(), height, width, 24)};

  std::printf("descriptor of a %zux%zu pair (%zu values per map), %d runs each, %s\n", width, height, n,
              repeats, pool ? "on a WorkerPool" : "threads started per call");
  double checksum = 0;
  for (unsigned t : threads) {
    std::vector<double> ms, cpu_ms;
    rd::Workspace workspace;  // reused across pairs, as rasr-extract does
    std::unique_ptr<rasr::WorkerPool> workers;
    if (pool && t > 1) workers = std::make_unique<rasr::WorkerPool>(t - 1);
    const rasr::WorkerPool::Use use(workers.get());
    checksum += rd::compute(maps, {t}, workspace)[0];  // warm-up: first-touch of the buffers
    for (int r = 0; r < repeats; ++r) {
      const auto start = rasr::Clock::now();
      const double cpu_start = process_cpu_ms();
      const rd::Descriptor d = rd::compute(maps, {t}, workspace);
      cpu_ms.push_back(process_cpu_ms() - cpu_start);
      ms.push_back(1000.0 * rasr::seconds_since(start));
      checksum += d[421];
    }
    std::sort(ms.begin(), ms.end());
    std::sort(cpu_ms.begin(), cpu_ms.end());
    std::printf("threads %u: wall median %.2f ms/pair, best %.2f; CPU (all threads) median %.2f ms/pair\n", t,
                ms[ms.size() / 2], ms.front(), cpu_ms[cpu_ms.size() / 2]);
  }
  std::printf("(checksum %.6g)\n", checksum);
  return 0;
}

// rasr-bench-load: what a process pays before its first command: loading a MASt3R checkpoint,
// the first navigation pair against later ones, and the process's peak memory.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <sys/mman.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "workload.hpp"
#include "rasr/backbone.hpp"
#include "rasr/error.hpp"
#include "rasr/io/progress.hpp"

namespace bb = rasr::backbone;

namespace {

using rasr::Clock;
using rasr::seconds_since;

// The process's peak resident set (VmHWM) and its current one (VmRSS), in MB.
double status_mb(const std::string& key) {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key + ":", 0) == 0) return std::stod(line.substr(key.size() + 1)) / 1024.0;
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

// GB/s at which this machine hands out fresh memory: 512 MiB of huge-page-advised anonymous
// memory touched once. A load writes about 3 GB of it (fp32), so where a virtual machine's host
// backs guest pages lazily (0.5-1.5 GB/s here against 10-30 GB/s for memory just freed) this,
// not the CPU, bounds load_seconds. Measured after the pairs, so it does not warm the load.
double fresh_memory_gb_per_s() {
  const std::size_t bytes = std::size_t(512) << 20;
  void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) return NAN;
  (void)madvise(p, bytes, MADV_HUGEPAGE);
  const auto t = Clock::now();
  for (std::size_t i = 0; i < bytes; i += 4096) static_cast<volatile char*>(p)[i] = 1;
  const double seconds = seconds_since(t);
  munmap(p, bytes);
  return static_cast<double>(bytes) / 1e9 / seconds;
}

// Minor page faults and system seconds so far (fresh memory the kernel zeroes on first touch),
// and user seconds: with system, the CPU a stage cost, which other processes' load changes far
// less than its wall time.
struct Usage {
  long faults = 0;
  double system = 0, user = 0;
  static Usage now() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_usec); };
    return {u.ru_minflt, seconds(u.ru_stime), seconds(u.ru_utime)};
  }
  std::string since(const Usage& before, const char* what) const {
    return fmt::format("{}_faults={} {}_system_seconds={:.2f} {}_user_seconds={:.2f}", what, faults - before.faults, what,
                       system - before.system, what, user - before.user);
  }
};

}  // namespace

int main(int argc, char** argv) {
  const auto process_start = Clock::now();
  rasr::backbone::keep_freed_memory();  // as every tool does: freed activations stay in the heap
  CLI::App app{
      "rasr-bench-load: the cost of a process's first command with a MASt3R checkpoint.\n\n"
      "Loads --checkpoint at --precision, then runs the navigation pair (both encoders, a->b with\n"
      "local features, b->a without) on random images --image-size wide and 3/4 of that high,\n"
      "once and then --runs more times, and prints one line:\n"
      "  precision=<p> load_seconds=<s> first_pair_seconds=<s> pair_seconds=<median of the runs>\n"
      "  first_over_steady=<ratio> first_command_seconds=<from process start to the first pair's end>\n"
      "  rss_after_load_mb=<MB> load_peak_rss_mb=<MB, the peak so far> peak_rss_mb=<MB>\n"
      "  first_pair_preparations=<n> packed_weights_mb=<MB>\n"
      "  plain_weights_mb=<MB> (the plain copies kept for other sizes) single_size=<0|1>\n"
      "  and per stage (load, first_pair, later_pairs) its minor page faults and system and user\n"
      "  CPU seconds (what a loaded machine distorts less than the wall times), and\n"
      "  fresh_memory_gb_per_s: how fast this machine faults in new memory (a virtual machine whose\n"
      "  host backs pages lazily is slow at it, and a load writes about 3 GB of it)\n"
      "first_pair_preparations counts the weight re-orders and primitives the first pair still made\n"
      "(0: everything was prepared at load for that size). Run one precision per process: the\n"
      "peak is the process's. The size prepared at load is the images' unless --no-prepare.\n\n"
      "--write-random PATH writes a checkpoint of the released architecture (ViT-L encoder, ViT-B\n"
      "decoder, DPT heads; about 2.75 GB) with random weights, for these measurements, and exits.\n\n"
      "Examples:\n"
      "  rasr-bench-load --write-random /var/tmp/mast3r_random.pth\n"
      "  rasr-bench-load --checkpoint /var/tmp/mast3r_random.pth --threads 2 --precision bf16\n"};
  std::string checkpoint, write_random, precision = "fp32", dpt_conv = "winograd4";
  int image_size = 512, threads = 0, runs = 2;
  bool no_prepare = false, single_size = false;
  app.add_option("--checkpoint", checkpoint, "MASt3R checkpoint (.pth, .safetensors or a folder)");
  app.add_option("--write-random", write_random, "write a released-size random-weight .pth here and exit");
  app.add_option("--precision", precision, "fp32 or bf16")->check(CLI::IsMember({"fp32", "bf16"}))->capture_default_str();
  app.add_option("--dpt-conv", dpt_conv, "winograd4, winograd2 or direct")->capture_default_str();
  app.add_option("--image-size", image_size, "image width; height is 3/4 of it")->capture_default_str();
  app.add_option("--threads", threads, "LibTorch threads (default: all cores)");
  app.add_option("--runs", runs, "pairs timed after the first; the median is reported")->capture_default_str();
  app.add_flag("--no-prepare", no_prepare, "do not prepare the images' size at load (the first pair does)");
  app.add_flag("--single-size", single_size,
               "load for the images' size only (Options::single_size, as rasr-run does): the plain 3x3 "
               "weights other sizes need are let go");
  if (auto rc = rasr::cli::parse(app, "rasr-bench-load", argc, argv)) return *rc;
  try {
    if (!write_random.empty()) {
      const auto t0 = Clock::now();
      bb::write_random_checkpoint(write_random, bb::Mast3rConfig::released(), 1);
      std::cout << fmt::format("wrote {} in {:.1f} s\n", write_random, seconds_since(t0));
      return 0;
    }
    if (checkpoint.empty()) throw rasr::InvalidArgument("--checkpoint or --write-random is required");
    bb::set_threads(threads);
    const int width = std::max(16, image_size / 16 * 16), height = std::max(16, image_size * 3 / 4 / 16 * 16);
    bb::Options options{bb::parse_precision(precision), bb::parse_dpt_conv(dpt_conv)};
    options.single_size = single_size;
    if (!no_prepare) {
      options.prepare_height = height;
      options.prepare_width = width;
    }
    const auto a = random_image(height, width, 1), b = random_image(height, width, 2);
    const Usage u0 = Usage::now();
    const auto t0 = Clock::now();
    const bb::Mast3r model = bb::Mast3r::load(checkpoint, options);
    const double load = seconds_since(t0);
    const double rss_after_load = status_mb("VmRSS"), peak_after_load = status_mb("VmHWM");
    const std::size_t before = bb::preparation_count();
    const Usage u1 = Usage::now();
    const auto t1 = Clock::now();
    navigation_pair(model, a, b);
    const Usage u2 = Usage::now();
    const double first = seconds_since(t1);
    const double first_command = seconds_since(process_start);
    const std::size_t preparations = bb::preparation_count() - before;
    std::vector<double> steady;
    for (int i = 0; i < runs; ++i) {
      const auto t = Clock::now();
      navigation_pair(model, a, b);
      steady.push_back(seconds_since(t));
    }
    const Usage u3 = Usage::now();
    std::sort(steady.begin(), steady.end());
    const double pair = steady.empty() ? NAN : steady[steady.size() / 2];
    const double peak = status_mb("VmHWM");
    const double fresh = fresh_memory_gb_per_s();  // after the peak is read: it maps 512 MiB
    std::cout << fmt::format(
        "precision={} load_seconds={:.3f} first_pair_seconds={:.3f} pair_seconds={:.3f} first_over_steady={:.3f} "
        "first_command_seconds={:.3f} rss_after_load_mb={:.0f} load_peak_rss_mb={:.0f} peak_rss_mb={:.0f} "
        "first_pair_preparations={} "
        "packed_weights_mb={:.0f} plain_weights_mb={:.0f} single_size={} image={}x{} threads={} {} {} {} "
        "fresh_memory_gb_per_s={:.2f}\n",
        precision, load, first, pair, first / pair, first_command, rss_after_load, peak_after_load, peak, preparations,
        static_cast<double>(model.packed_weight_bytes()) / 1048576.0,
        static_cast<double>(model.plain_weight_bytes()) / 1048576.0, single_size ? 1 : 0, height, width, bb::threads(), u1.since(u0, "load"), u2.since(u1, "first_pair"), u3.since(u2, "later_pairs"), fresh);
    return 0;
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-load: error: " << e.what() << "\n";
    return 1;
  }
}

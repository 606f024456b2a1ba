// rasr-bench-navigator: the cost of one rasr::Navigator::navigate() call and the share of each
// stage (decode, preprocess, backbone, descriptor, heads, heading, calibration), for the
// two-image call and per frame toward a fixed goal (set_goal + navigate(current)).
//
//   rasr-bench-navigator                                   # fixture model, 128 px (tests/data)
//   rasr-bench-navigator --backbone MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth
//   rasr-bench-navigator --released-random                 # released architecture, random weights
//
// With --backbone or --released-random the released configuration is timed: 512 px, the
// bundled calibration, and the released head c in all four head slots unless --heads is given
// (the four released heads share one architecture family, so the cost is the same).
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <time.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/clock.hpp"
#include "rasr/backbone.hpp"
#include "rasr/error.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/navigator/navigator.hpp"

namespace fs = std::filesystem;

namespace {

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  const fs::path source_dir = RASR_SOURCE_DIR;
  CLI::App app{
      "rasr-bench-navigator: time rasr::Navigator::navigate() on one image pair, per stage.\n\n"
      "Default: the fixture model (tests/data/mast3r, 128 px) with the four test heads. With\n"
      "--backbone (a MASt3R checkpoint) or --released-random, the released configuration\n"
      "(512 px, bundled calibration, released head c in every head slot unless --heads).\n"
      "Prints a table of median seconds and shares per stage of the two-image call, the per-frame\n"
      "seconds with a fixed goal (set_goal once, then navigate(current): the goal's encoder is not\n"
      "run again), and a JSON summary line.\n\n"
      "--stop-latency N: N more fixed-goal calls, each stopped by a rasr::StopSource from another\n"
      "thread at an even fraction of the call's median time (1/(N+1), 2/(N+1), ...); prints the\n"
      "worst and median seconds from request_stop() to the call's return (status cancelled).\n"
      "The released size: --released-random --stop-latency 10."};
  std::string backbone, current, goal;
  std::vector<std::string> heads;
  bool released_random = false;
  int repeats = 5, warmup = 1, threads = 0, image_size = 0, stop_trials = 0;
  std::string precision = "fp32";
  app.add_option("--backbone", backbone, "MASt3R checkpoint for the released configuration");
  app.add_flag("--released-random", released_random,
               "released ViT-L/ViT-B architecture with random weights (no checkpoint needed; ~2.6 GB RAM)");
  app.add_option("--heads", heads, "head checkpoints (default: fixture heads, or release head c x 4)");
  app.add_option("--current", current, "current image (default: tests/data/mast3r/image_a.png)");
  app.add_option("--goal", goal, "goal image (default: tests/data/mast3r/image_b.png)");
  app.add_option("--image-size", image_size, "long side (default: 128 fixture, 512 released)");
  app.add_option("--repeats", repeats, "timed calls")->capture_default_str();
  app.add_option("--warmup", warmup, "untimed calls first")->capture_default_str();
  app.add_option("--stop-latency", stop_trials, "stopped calls to time (0: none)")->capture_default_str();
  app.add_option("--threads", threads, "LibTorch / descriptor threads (0: all cores)")->capture_default_str();
  app.add_option("--precision", precision, "backbone arithmetic: fp32 or bf16")
      ->check(CLI::IsMember({"fp32", "bf16"}))
      ->capture_default_str();
  if (auto rc = rasr::cli::parse(app, "rasr-bench-navigator", argc, argv)) return *rc;

  try {
    const fs::path data = source_dir / "tests" / "data";
    const bool released = released_random || !backbone.empty();
    rasr::NavigatorConfig config;
    config.threads = threads;
    config.backbone_options.precision = rasr::backbone::parse_precision(precision);
    config.image_size = image_size > 0 ? image_size : (released ? 512 : 128);
    if (!heads.empty()) {
      config.heads.assign(heads.begin(), heads.end());
    } else if (released) {
      config.heads.assign(4, rasr::io::release_dir() / "distance_head_c.pt");
    } else {
      config.heads = {data / "heads" / "hierarchical.pt", data / "heads" / "specialist.pt",
                      data / "heads" / "bucket_hybrid.pt", data / "heads" / "public_mlp.pt"};
    }
    const fs::path a = current.empty() ? data / "mast3r" / "image_a.png" : fs::path(current);
    const fs::path b = goal.empty() ? data / "mast3r" / "image_b.png" : fs::path(goal);

    const auto load0 = rasr::Clock::now();
    std::optional<rasr::Navigator> nav;
    if (released_random) {
      std::cerr << "rasr-bench-navigator: building the released architecture with random weights...\n";
      rasr::backbone::Mast3rConfig released_config = rasr::backbone::Mast3rConfig::released();
      released_config.precision = config.backbone_options.precision;
      nav.emplace(config, rasr::backbone::Mast3r::random(released_config, 1));
    } else {
      config.backbone = released ? fs::path(backbone) : data / "mast3r" / "model.pth";
      nav.emplace(config);
    }
    const double load_seconds = rasr::seconds_since(load0);
    std::cerr << "rasr-bench-navigator: " << nav->summary() << "\n";

    for (int i = 0; i < warmup; ++i) nav->navigate(a, b);
    std::map<std::string, std::vector<double>> stage_times;
    std::vector<double> totals, cpu;
    rasr::NavigationTrace trace;
    rasr::Command cmd;
    for (int i = 0; i < repeats; ++i) {
      const double c0 = process_cpu_seconds();
      cmd = nav->navigate(a, b, &trace);
      cpu.push_back(process_cpu_seconds() - c0);
      for (const auto& [stage, seconds] : trace.timings.stages()) stage_times[stage].push_back(seconds);
      totals.push_back(trace.timings.total);
    }
    // Per frame toward a fixed goal: the same pair, the goal encoded once.
    const auto goal0 = rasr::Clock::now();
    nav->set_goal(b);
    const double set_goal_seconds = rasr::seconds_since(goal0);
    std::vector<double> frame_totals, frame_backbone;
    rasr::Command frame_cmd;
    for (int i = 0; i < repeats; ++i) {
      rasr::NavigationTrace frame;
      frame_cmd = nav->navigate(a, &frame);
      frame_totals.push_back(frame.timings.total);
      frame_backbone.push_back(frame.timings.backbone);
    }
    if (frame_cmd.heading_deg != cmd.heading_deg || frame_cmd.distance_m != cmd.distance_m)
      throw rasr::Error("the fixed-goal command differs from the two-image command");
    const double total = median(totals);
    std::cout << fmt::format("navigate(): {} timed calls after {} warm-up, {} LibTorch threads, input {}x{}\n", repeats,
                             warmup, rasr::backbone::threads(), trace.input_size[0], trace.input_size[1]);
    std::cout << fmt::format("{:<12} {:>12} {:>8}\n", "stage", "median [s]", "share");
    std::string json = "{";
    for (const auto& [stage, seconds] : trace.timings.stages()) {
      (void)seconds;
      const double m = median(stage_times[stage]);
      std::cout << fmt::format("{:<12} {:>12.6f} {:>7.2f}%\n", stage, m, total > 0 ? 100.0 * m / total : 0.0);
      json += fmt::format("\"{}_s\": {:.6f}, ", stage, m);
    }
    std::cout << fmt::format("{:<12} {:>12.6f} {:>7.2f}%   (min {:.6f}, max {:.6f}; CPU {:.3f} s per call)\n", "total",
                             total, 100.0, *std::min_element(totals.begin(), totals.end()),
                             *std::max_element(totals.begin(), totals.end()), median(cpu));
    json += fmt::format("\"total_s\": {:.6f}, \"cpu_s\": {:.6f}, \"load_s\": {:.3f}, \"threads\": {}, \"input\": [{}, {}], "
                        "\"heading_deg\": {:.6f}, \"distance_m\": {:.6f}}}",
                        total, median(cpu), load_seconds, rasr::backbone::threads(), trace.input_size[0],
                        trace.input_size[1], cmd.heading_deg, cmd.distance_m);
    std::cout << fmt::format("fixed goal: set_goal {:.6f} s once, then per frame {:.6f} s (backbone {:.6f} s) vs "
                             "{:.6f} s for the two-image call ({:.2f}x)\n",
                             set_goal_seconds, median(frame_totals), median(frame_backbone), total,
                             median(frame_totals) / total);
    json.pop_back();
    json += fmt::format(", \"frame_s\": {:.6f}, \"frame_backbone_s\": {:.6f}, \"set_goal_s\": {:.6f}, \"precision\": \"{}\"}}",
                        median(frame_totals), median(frame_backbone), set_goal_seconds, precision);
    std::cout << json << "\n";
    if (stop_trials > 0) {
      // A stop at an even spread of moments through the call; the latency is request to return.
      const double frame = median(frame_totals);
      std::vector<double> latencies;
      int finished = 0;
      for (int i = 0; i < stop_trials; ++i) {
        rasr::StopSource source;
        rasr::CallOptions call;
        call.stop = source.token();
        const double at = frame * (i + 1) / (stop_trials + 1);
        std::chrono::steady_clock::time_point requested;
        std::thread stopper([&] {
          std::this_thread::sleep_for(std::chrono::duration<double>(at));
          requested = std::chrono::steady_clock::now();
          source.request_stop();
        });
        const rasr::Command c = nav->navigate(a, call);
        const auto returned = std::chrono::steady_clock::now();
        stopper.join();
        if (c.status == rasr::CommandStatus::cancelled) {
          latencies.push_back(std::chrono::duration<double>(returned - requested).count());
        } else {
          ++finished;  // the call ended before the request
        }
      }
      const double worst = latencies.empty() ? 0.0 : *std::max_element(latencies.begin(), latencies.end());
      std::cout << fmt::format("stop latency: {} stopped calls ({} finished first), worst {:.6f} s, median {:.6f} s "
                               "(per-frame call {:.3f} s)\n",
                               latencies.size(), finished, worst, latencies.empty() ? 0.0 : median(latencies), frame);
      std::cout << fmt::format("{{\"stop_latency_worst_s\": {:.6f}, \"stop_latency_median_s\": {:.6f}, \"stopped\": {}, "
                               "\"finished_first\": {}, \"frame_s\": {:.6f}}}\n",
                               worst, latencies.empty() ? 0.0 : median(latencies), latencies.size(), finished, frame);
    }
    const double gflop = nav->backbone_config().pair_gflop(trace.input_size[0], trace.input_size[1], 2);
    std::cout << fmt::format("backbone: {:.1f} GFLOP per pair (both directions, local features of a->b), "
                             "{:.1f} GFLOP/s achieved\n", gflop,
                             gflop / std::max(1e-9, median(stage_times["backbone"])));
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-navigator: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

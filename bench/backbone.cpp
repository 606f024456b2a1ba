// rasr-bench-backbone: times the MASt3R pair forward per stage, precision and DPT convolution
// algorithm, each DPT 3x3 layer directly and by Winograd, and measures what bf16 changes against
// fp32 (--drift) or Winograd against the direct convolution (--drift-dpt).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "workload.hpp"
#include "rasr/array.hpp"
#include "rasr/backbone.hpp"
#include "rasr/backbone/probes.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/progress.hpp"

namespace fs = std::filesystem;
namespace bb = rasr::backbone;

namespace {

using rasr::Clock;

using rasr::seconds_since;

// CPU seconds of the whole process: on a shared machine, wall time includes waiting for a core.
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

struct Setup {
  std::string checkpoint;
  std::uint64_t seed = 0;
};

bb::Mast3r build(const Setup& s, bb::Precision precision, int dpt_winograd_tile) {
  if (!s.checkpoint.empty()) return bb::Mast3r::load(s.checkpoint, precision, dpt_winograd_tile);
  bb::Mast3rConfig config = bb::Mast3rConfig::released();
  config.precision = precision;
  config.dpt_winograd_tile = dpt_winograd_tile;
  return bb::Mast3r::random(config, s.seed);
}

using bb::dpt_conv_name;

struct Timing {
  double navigation = 0, forward = 0, navigation_cpu = 0;
  std::vector<bb::StageTime> stages;  // per navigation pair
};

Timing time_model(const bb::Mast3r& model, const xt::xtensor<float, 4>& a, const xt::xtensor<float, 4>& b, int runs) {
  auto t0 = Clock::now();
  navigation_pair(model, a, b);
  std::cout << fmt::format("  warm-up: {:.3f} s\n", seconds_since(t0));
  std::vector<double> nav, fwd, cpu;
  bb::take_profile();
  for (int i = 0; i < runs; ++i) {
    bb::set_profiling(true);
    t0 = Clock::now();
    const double c0 = process_cpu_seconds();
    navigation_pair(model, a, b);
    nav.push_back(seconds_since(t0));
    cpu.push_back(process_cpu_seconds() - c0);
    bb::set_profiling(false);
    t0 = Clock::now();
    (void)model.forward_pair(a, b);
    fwd.push_back(seconds_since(t0));
    std::cout << fmt::format("  run {}: navigation pair {:.3f} s ({:.3f} CPU s), forward_pair {:.3f} s\n", i + 1,
                             nav.back(), cpu.back(), fwd.back());
    std::cout.flush();
  }
  Timing t{median(nav), median(fwd), median(cpu), bb::take_profile()};
  for (auto& s : t.stages) {
    s.seconds /= runs;
    s.gflop /= runs;
    s.calls /= runs;
  }
  return t;
}

// The per-stage table: each region, its ops, and what its ops leave ("other").
void print_stages(const std::vector<bb::StageTime>& stages, double total) {
  std::cout << fmt::format("  {:<22} {:>9} {:>7} {:>9} {:>9}\n", "stage", "seconds", "share", "GFLOP", "GFLOP/s");
  auto row = [&](const std::string& name, double s, double g) {
    std::cout << fmt::format("  {:<22} {:>9.3f} {:>6.1f}% {:>9.1f} {:>9}\n", name, s, 100 * s / total, g,
                             g > 0 && s > 0 ? fmt::format("{:.1f}", g / s) : std::string("-"));
  };
  double covered = 0;
  for (const char* region : {"encoder", "decoder", "dpt", "local_mlp", "postprocess"}) {
    double seconds = 0, ops = 0, flop = 0;
    std::vector<const bb::StageTime*> parts;
    for (const auto& s : stages) {
      if (s.stage == region) seconds = s.seconds;
      else if (s.stage.rfind(std::string(region) + ".", 0) == 0) parts.push_back(&s);
    }
    for (const auto* p : parts) {
      ops += p->seconds;
      flop += p->gflop;
    }
    row(region, seconds, flop);
    for (const auto* p : parts) row("  " + p->stage.substr(p->stage.find('.') + 1), p->seconds, p->gflop);
    if (!parts.empty()) row("  other", seconds - ops, 0);
    covered += seconds;
  }
  row("outside the regions", total - covered, 0);
}

// Per pixel, ||got - ref|| / ||ref|| over the last axis of width `channels` (1 for scalar maps).
template <class View>
std::vector<double> pixel_relative_differences(const View& ref, const View& got, std::size_t channels) {
  std::vector<double> out;
  const float *rp = ref.data(), *gp = got.data();
  for (std::size_t i = 0; i + channels <= ref.size(); i += channels) {
    double num = 0, den = 0;
    for (std::size_t c = 0; c < channels; ++c) {
      const double r = rp[i + c], d = static_cast<double>(gp[i + c]) - r;
      num += d * d;
      den += r * r;
    }
    if (std::isfinite(num) && std::isfinite(den) && den > 0) out.push_back(std::sqrt(num / den));
  }
  return out;
}

// What `got` changes against `ref` (the same weights), for one pair: per output and per descriptor
// column. ref_name and got_name label them ("fp32" and "bf16", "direct" and "winograd4").
int drift(const bb::Mast3r& reference, const std::string& ref_name, const bb::Mast3r& changed,
          const std::string& got_name, bool checkpoint, const xt::xtensor<float, 4>& a,
          const xt::xtensor<float, 4>& b, int threads) {
  std::cout << fmt::format("drift: {} ({}), pair {}x{}, {} vs {}\n", reference.source(),
                           checkpoint ? "checkpoint" : "released architecture", a.shape()[2], a.shape()[3], ref_name,
                           got_name);
  const bb::PairOutputs ref = reference.forward_pair(a, b), got = changed.forward_pair(a, b);
  std::cout << fmt::format("per output, over pixels of both directions: relative difference ||{1} - {0}|| / ||{0}|| "
                           "of each\npixel's value (3-vector for point maps, 24-vector for descriptors, scalar for "
                           "confidences)\n",
                           ref_name, got_name);
  std::cout << fmt::format("| {:<26} | {:>12} | {:>12} |\n", "output", "median", "max");
  std::cout << "|----------------------------|--------------|--------------|\n";
  const auto ref_named = ref.named(), got_named = got.named();
  for (std::size_t i = 0; i < ref_named.size(); ++i) {
    const auto& r = ref_named[i].second;
    const std::size_t channels = r.dimension() == 4 ? r.shape()[3] : 1;
    const auto rel = pixel_relative_differences(r, got_named[i].second, channels);
    std::cout << fmt::format("| {:<26} | {:>12.3e} | {:>12.3e} |\n", ref_named[i].first, median(rel),
                             rel.empty() ? NAN : *std::max_element(rel.begin(), rel.end()));
  }
  rasr::descriptor::Options options;
  options.threads = threads > 0 ? static_cast<unsigned>(threads) : 0u;
  auto describe = [&](const bb::PairOutputs& o) {
    return rasr::descriptor::compute(rasr::descriptor::pair_maps(o.pred1_pts3d, o.pred2_pts3d_in_other_view,
                                                                 o.pred1_conf, o.pred2_conf, o.pred1_desc,
                                                                 o.pred2_desc),
                                     options);
  };
  const auto dr = describe(ref), dg = describe(got);
  const auto& names = rasr::descriptor::feature_names();
  std::cout << fmt::format("per descriptor column: |{1} - {0}| / |{0}| (columns whose {0} value is 0 or not finite: "
                           "absolute difference, marked abs)\n",
                           ref_name, got_name);
  std::map<std::string, std::vector<double>> groups;
  for (std::size_t j = 0; j < names.size(); ++j) {
    const double r = dr[j], g = dg[j];
    const bool relative = std::isfinite(r) && r != 0;
    const double d = relative ? std::abs(g - r) / std::abs(r) : std::abs(g - r);
    std::cout << fmt::format("column {:>3} {:<40} {} {:>14.7g} {} {:>14.7g} {} {:.3e}\n", j, names[j], ref_name, r,
                             got_name, g, relative ? "rel" : "abs", d);
    if (!relative) continue;
    const std::string group = j < rasr::descriptor::kPointFeatures ? "point-map statistics (144)"
                              : j < rasr::descriptor::kPointFeatures + rasr::descriptor::kConfidenceFeatures
                                  ? "confidence statistics (28)"
                                  : "descriptor statistics (250)";
    if (std::isfinite(d)) groups[group].push_back(d);
  }
  std::cout << fmt::format("| {:<28} | {:>8} | {:>12} | {:>12} |\n", "descriptor columns", "compared", "median rel",
                           "max rel");
  std::cout << "|------------------------------|----------|--------------|--------------|\n";
  for (const auto& [group, values] : groups)
    std::cout << fmt::format("| {:<28} | {:>8} | {:>12.3e} | {:>12.3e} |\n", group, values.size(), median(values),
                             *std::max_element(values.begin(), values.end()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  CLI::App app{
      "rasr-bench-backbone: time the MASt3R pair forward, per stage, after a warm-up run.\n\n"
      "Without --checkpoint the released configuration (ViT-L/16 encoder 1024/24/16, ViT-B decoder\n"
      "768/12/12, DPT 256 with layers 96/192/384/768, local features 24 + conf) is built with\n"
      "random weights. Images are random, --image-size wide and 3/4 of that high (512 -> 512x384).\n\n"
      "Each run times the navigation pair (both encoders, a->b with local features, b->a without:\n"
      "what rasr::Navigator runs) and forward_pair (all four local-feature maps). A table gives the\n"
      "seconds, GFLOP and GFLOP/s of each stage of the navigation pair (encoder and decoder\n"
      "linears and attention, DPT convolutions and upsampling, local-feature MLP, post-processing).\n"
      "The last line per precision is `precision=<p> seconds_per_pair=<s> gflops=<GFLOP/s>` (the\n"
      "navigation pair; FLOPs of every matmul and convolution counted analytically). Before it,\n"
      "`roofline_ratio=<r>`: seconds_per_pair x the fp32 matmul peak measured in the same run /\n"
      "the pair's GFLOP (1.0 = the pair's nominal FLOPs at the peak; below 1.0 is faster). With\n"
      "`--precision fp32 bf16` both run in one process and the ratio is printed.\n\n"
      "--dpt-conv picks how the DPT heads' 3x3 convolutions run: winograd4 (the default, F(4x4,3x3):\n"
      "oneDNN's own kernel where it has one for the layer, as on AVX-512, else rasr's on oneDNN\n"
      "matmuls), winograd2 (F(2x2,3x3), rasr's) or direct (LibTorch's convolution); several are\n"
      "timed in one process, each precision with each. Before the pairs, every such layer is timed\n"
      "once directly and once by each Winograd asked for, oneDNN's too for winograd4 (`dpt_conv3x3\n"
      "...` lines: seconds per convolution, the largest difference from the direct result over the\n"
      "largest output, and the seconds the layer's convolutions save per DPT head as the model runs\n"
      "them). Then, per precision, the attention of the model's three shapes (encoder self,\n"
      "decoder self and cross) by the kernels the model runs and by oneDNN's matmul (`attention\n"
      "...` lines: seconds, GFLOP/s, share of the fp32 peak, largest difference between the two).\n\n"
      "--linear-floor MB times each linear shape of the model (fp32, with its fused GELU or\n"
      "residual sum) hot, one layer repeated, and cold, layers with weights of their own (MB in\n"
      "all; the model's are about 2,400 MB) run in turn: what the weights' coming from memory costs\n"
      "against the peak (`linear ...` lines).\n\n"
      "--drift builds fp32 and bf16 models from the same weights and prints, for one pair, per\n"
      "output the median and max per-pixel relative difference, and per descriptor column the\n"
      "relative difference (docs/performance.md's drift table). --drift-dpt does the same for the direct\n"
      "DPT convolution against the first --dpt-conv Winograd, in fp32.\n\n"
      "Examples:\n"
      "  rasr-bench-backbone --threads 2 --runs 1 --precision fp32 bf16\n"
      "  rasr-bench-backbone --threads 2 --runs 2 --dpt-conv direct winograd4\n"
      "  rasr-bench-backbone --threads 2 --runs 0 --linear-floor 2400\n"
      "  rasr-bench-backbone --drift --checkpoint tests/data/mast3r/model.pth --image-size 128 \\\n"
      "      --current tests/data/mast3r/image_a.png --goal tests/data/mast3r/image_b.png\n"};
  Setup setup;
  std::string current, goal;
  std::vector<std::string> precisions{"fp32"};
  int image_size = 512, threads = 0, runs = 3, matmul_n = 2048;
  double linear_floor_mb = 0;
  std::vector<std::string> dpt_convs{"winograd4"};
  bool drift_mode = false, drift_dpt = false;
  app.add_option("--checkpoint", setup.checkpoint, "load this checkpoint instead of random weights")
      ->check(CLI::ExistingPath);
  app.add_option("--seed", setup.seed, "seed of the random weights")->capture_default_str();
  app.add_option("--image-size", image_size, "image width; height is 3/4 of it (multiples of 16)")
      ->capture_default_str();
  app.add_option("--current", current, "image file for view a (preprocessed at --image-size); "
                                                  "default: random pixels");
  app.add_option("--goal", goal, "image file for view b");
  app.add_option("--threads", threads, "LibTorch threads (default: all cores)");
  app.add_option("--runs", runs, "timed runs after the warm-up; the median is reported")->capture_default_str();
  app.add_option("--precision", precisions, "fp32 and/or bf16, timed in this order")->capture_default_str();
  app.add_option("--linear-floor", linear_floor_mb,
                 "before the pairs, time each linear shape of the model hot (one layer repeated) and cold (layers "
                 "with their own weights, this many MB in all, run in turn); 0 skips it")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--matmul-size", matmul_n, "n of the n x n x n peak-rate matmul (0 skips it)")
      ->capture_default_str();
  app.add_option("--dpt-conv", dpt_convs, "direct, winograd2 and/or winograd4, timed in this order")
      ->check(CLI::IsMember({"direct", "winograd2", "winograd4"}))
      ->capture_default_str();
  app.add_flag("--drift", drift_mode, "compare fp32 and bf16 outputs and descriptors instead of timing");
  app.add_flag("--drift-dpt", drift_dpt,
               "compare the direct DPT convolution's outputs and descriptors with Winograd's instead of timing");
  if (auto rc = rasr::cli::parse(app, "rasr-bench-backbone", argc, argv)) return *rc;

  try {
    bb::set_threads(threads);
    const int ps = 16;
    const int width = std::max(ps, image_size / ps * ps);
    const int height = std::max(ps, image_size * 3 / 4 / ps * ps);
    rasr::image::PreprocessOptions prep;
    prep.size = image_size;
    const xt::xtensor<float, 4> a = current.empty() ? random_image(height, width, 1) : rasr::image::load_image(current, prep);
    const xt::xtensor<float, 4> b = goal.empty() ? random_image(height, width, 2) : rasr::image::load_image(goal, prep);
    std::vector<int> tiles;
    for (const auto& c : dpt_convs) tiles.push_back(bb::parse_dpt_conv(c));
    const bool checkpoint = !setup.checkpoint.empty();
    if (drift_mode) {
      const int tile = tiles.front();
      return drift(build(setup, bb::Precision::fp32, tile), "fp32", build(setup, bb::Precision::bf16, tile), "bf16",
                   checkpoint, a, b, threads);
    }
    if (drift_dpt) {
      const auto it = std::find_if(tiles.begin(), tiles.end(), [](int t) { return t != 0; });
      const int tile = it == tiles.end() ? 4 : *it;
      return drift(build(setup, bb::Precision::fp32, 0), "direct", build(setup, bb::Precision::fp32, tile),
                   dpt_conv_name(tile), checkpoint, a, b, threads);
    }

    std::vector<bb::Precision> wanted;
    for (const auto& p : precisions) wanted.push_back(bb::parse_precision(p));
    for (const auto p : wanted) bb::require_precision(p);
    std::cout << fmt::format("cpu: {}\n", bb::CpuFeatures::detect().summary());
    std::cout << fmt::format("threads: {}, image: {}x{} (H x W), runs: {}\n", bb::threads(), a.shape()[2], a.shape()[3], runs);
    // Which code each figure below comes from on this CPU.
    for (const auto p : wanted) {
      bb::Mast3rConfig released = bb::Mast3rConfig::released();
      released.precision = p;
      std::cout << fmt::format("kernels ({}): attention {}\n", bb::to_string(p), bb::attention_kernel(released));
    }
    const std::string config = bb::torch_config();
    for (const char* key : {"BLAS_INFO", "LAPACK_INFO", "USE_MKLDNN", "USE_OPENMP"}) {
      const auto at = config.find(key);
      if (at != std::string::npos)
        std::cout << "torch: " << config.substr(at, config.find_first_of(",\n", at) - at) << "\n";
    }
    double peak = 0;
    if (matmul_n > 0) {
      const auto rates = bb::measure_matmul_gflops(matmul_n, 3);
      peak = rates.best();
      std::cout << fmt::format("matmul_gflops: torch::mm {:.1f}, oneDNN {:.1f} (fp32, {}^3)\n", rates.blas,
                               rates.onednn, matmul_n);
      std::cout << fmt::format("matmul_peak_gflops={:.1f}\n", peak);
    }
    {
      // Whether oneDNN's own Winograd would apply to the DPT 3x3 convolutions on this CPU, and what
      // rasr's saves on each: per convolution, and per DPT head (count convolutions).
      const int h = static_cast<int>(a.shape()[2]), w = static_cast<int>(a.shape()[3]);
      std::size_t offered = 0;
      for (const auto& c : bb::probe_dpt_convolutions(bb::Mast3rConfig::released(), h, w))
        offered += !c.winograd.empty();
      for (const int tile : tiles) {
        if (!tile) continue;
        double direct_total = 0, winograd_total = 0, model_total = 0;
        for (const auto& c : bb::measure_dpt_convolutions(bb::Mast3rConfig::released(), h, w, tile)) {
          // The model runs oneDNN's own F(4x4) kernel where it has one, rasr's elsewhere.
          const bool theirs = c.onednn_seconds > 0;
          const double used = theirs ? c.onednn_seconds : c.winograd_seconds;
          std::cout << fmt::format(
              "dpt_conv3x3 {} ({} x {}->{} on {}x{}): direct {:.4f} s ({}), {} {:.4f} s, max_rel_diff {:.2e}; "
              "oneDNN winograd: {}{}; saves {:.4f} s per head\n",
              c.layer, c.count, c.in, c.out, c.height, c.width, c.direct_seconds, c.direct, dpt_conv_name(tile),
              c.winograd_seconds, c.max_relative_difference, c.winograd.empty() ? "not offered" : c.winograd,
              theirs ? fmt::format(" {:.4f} s, max_rel_diff {:.2e} (used)", c.onednn_seconds,
                                   c.onednn_max_relative_difference)
                     : std::string(),
              c.count * (c.direct_seconds - used));
          direct_total += c.count * c.direct_seconds;
          winograd_total += c.count * c.winograd_seconds;
          model_total += c.count * used;
        }
        std::cout << fmt::format("dpt_conv3x3_per_head: direct {:.3f} s, {} {:.3f} s ({:.2f}x), as the model runs them "
                                 "{:.3f} s ({:.2f}x)\n",
                                 direct_total, dpt_conv_name(tile), winograd_total, direct_total / winograd_total,
                                 model_total, direct_total / model_total);
      }
      std::cout << fmt::format("onednn_winograd_layers={}/10\n", offered);
    }
    {
      // Attention's two products per shape by the kernels the model runs and by oneDNN's matmul
      // (one image, all heads, RoPE and softmax included).
      const int h = static_cast<int>(a.shape()[2]), w = static_cast<int>(a.shape()[3]);
      for (const auto precision : wanted)
        for (const auto& p : bb::measure_attention(bb::Mast3rConfig::released(), h, w, precision)) {
          const std::string share = peak > 0 ? fmt::format(", {:.2f} of the fp32 peak", p.gflop / p.seconds / peak) : "";
          std::cout << fmt::format(
              "attention {} ({} heads x {} queries x {} keys x {}, {}): {} {:.4f} s ({:.1f} GFLOP/s{}), "
              "oneDNN matmul {:.4f} s ({:.1f} GFLOP/s), max_abs_diff {:.2e}\n",
              p.what, p.heads, p.queries, p.keys, p.head_dim, bb::to_string(precision), p.kernel, p.seconds,
              p.gflop / p.seconds, share, p.onednn_seconds, p.gflop / p.onednn_seconds, p.max_abs_difference);
        }
    }
    if (linear_floor_mb > 0) {
      // The linears against the peak: in the cache, and with a model-sized set of weights.
      const int h = static_cast<int>(a.shape()[2]), w = static_cast<int>(a.shape()[3]);
      for (const auto& p : bb::measure_linears(bb::Mast3rConfig::released(), h, w, linear_floor_mb * 1e6)) {
        const std::string share = peak > 0 ? fmt::format(" ({:.2f} / {:.2f} of the peak)", p.hot_gflops / peak,
                                                         p.cold_gflops / peak)
                                            : "";
        std::cout << fmt::format("linear {} ({}x{}:{}x{}{}): hot {:.1f} GFLOP/s, {} layers cold {:.1f} GFLOP/s{}\n",
                                 p.what, p.rows, p.in, p.in, p.out, p.post.empty() ? "" : ", " + p.post,
                                 p.hot_gflops, p.cold_layers, p.cold_gflops, share);
      }
    }
    std::map<std::pair<bb::Precision, int>, double> seconds;
    for (const auto precision : wanted)
      for (const int tile : tiles) {
        const auto t_load = Clock::now();
        const bb::Mast3r model = build(setup, precision, tile);
        std::cout << fmt::format("== precision {}, DPT convolutions {}: {} (ready in {:.1f} s)\n",
                                 bb::to_string(precision), dpt_conv_name(tile), model.source(), seconds_since(t_load));
        std::cout << model.config().summary() << "\n";
        const int h = static_cast<int>(a.shape()[2]), w = static_cast<int>(a.shape()[3]);
        const double nav_gflop = model.config().pair_gflop(h, w, 2), fwd_gflop = model.config().pair_gflop(h, w, 4);
        std::cout << fmt::format("work: {:.1f} GFLOP per navigation pair, {:.1f} GFLOP per forward_pair (analytic, "
                                 "convolutions counted as direct)\n",
                                 nav_gflop, fwd_gflop);
        const Timing t = time_model(model, a, b, std::max(1, runs));
        std::cout << "  per stage, navigation pair (mean of the timed runs):\n";
        print_stages(t.stages, t.navigation);
        std::cout << fmt::format("  forward_pair: {:.3f} s, {:.1f} GFLOP/s\n", t.forward, fwd_gflop / t.forward);
        if (peak > 0 && precision == bb::Precision::fp32)
          std::cout << fmt::format("share_of_matmul_peak={:.2f}\n", nav_gflop / t.navigation / peak);
        // The pair's time over what its nominal FLOPs take at the fp32 matmul peak of this run:
        // below 1 is faster than the roofline (fewer FLOPs than counted, or bf16 above the peak).
        if (peak > 0)
          std::cout << fmt::format(
              "roofline_ratio={:.3f} (precision {}, dpt_conv {}, fp32 matmul peak {:.1f} GFLOP/s, {:.1f} GFLOP)\n",
              t.navigation * peak / nav_gflop, bb::to_string(precision), dpt_conv_name(tile), peak, nav_gflop);
        std::cout << fmt::format(
            "precision={} seconds_per_pair={:.4f} gflops={:.1f} cpu_seconds_per_pair={:.4f} dpt_conv={}\n",
            bb::to_string(precision), t.navigation, nav_gflop / t.navigation, t.navigation_cpu, dpt_conv_name(tile));
        std::cout.flush();
        seconds[{precision, tile}] = t.navigation;
      }
    for (const int tile : tiles) {
      const auto fp32 = seconds.find({bb::Precision::fp32, tile}), bf16 = seconds.find({bb::Precision::bf16, tile});
      if (fp32 != seconds.end() && bf16 != seconds.end())
        std::cout << fmt::format("bf16_over_fp32={:.3f} (dpt_conv {})\n", bf16->second / fp32->second,
                                 dpt_conv_name(tile));
    }
    for (const auto precision : wanted) {
      const auto direct = seconds.find({precision, 0});
      if (direct == seconds.end()) continue;
      for (const int tile : tiles)
        if (tile)
          std::cout << fmt::format("{}_over_direct={:.3f} (precision {})\n", dpt_conv_name(tile),
                                   seconds[{precision, tile}] / direct->second, bb::to_string(precision));
    }
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-backbone: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

// rasr-run: navigation commands toward a goal view, one JSON line per current view (a list of
// files, or a watched folder of incoming frames).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <csignal>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/backbone.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/navigator/frames.hpp"
#include "rasr/navigator/overlay.hpp"

namespace fs = std::filesystem;

namespace {
volatile std::sig_atomic_t interrupted = 0;
extern "C" void on_interrupt(int) { interrupted = 1; }
}  // namespace

int main(int argc, char** argv) {
  rasr::backbone::keep_freed_memory();  // the tool owns its process: freed activations stay in the heap
  CLI::App app{
      "rasr-run: navigation commands toward a goal view, one JSON line per current view.\n\n"
      "Runs the whole RASR pipeline (preprocessing, symmetric MASt3R inference, the 422-value\n"
      "descriptor, the distance heads, stacking, calibration, heading). The goal is encoded once;\n"
      "each current view then runs only what depends on it. Each frame prints one line:\n"
      "  {\"current\": \"a.jpg\", \"heading_deg\": ..., \"distance_m\": ...}\n"
      "in the order given, with its status (ok, same_view, degraded, failed or cancelled) and the\n"
      "reasons of a degraded one, the continuous values before the snap, the candidates' spread, the\n"
      "geometric inlier fraction, the calibrated intervals (null without them) and whether the\n"
      "arrival rule holds (--arrival-distance). heading_deg is\n"
      "in [-180, 180), positive turns right; distance_m is signed metres, negative flies backwards\n"
      "(docs/command.md). --verbose adds the head candidates, phi, the stacker bucket, the\n"
      "calibration regime and per-stage timings. Two identical pictures (decoded pixels) give\n"
      "(0, 0) with status same_view; --same-view name applies the dataset's file-name rule instead.\n"
      "A frame that fails (undecodable, another aspect ratio than the goal's with --aspect refuse, a\n"
      "failed pose fit) prints {\"current\": ..., \"status\": \"failed\", \"reasons\": [...],\n"
      "\"error\": ...} (and the message on stderr); the others still run, and the exit status is then 1.\n"
      "--overlay DIR writes each frame's picture, DIR/<frame stem>.png: the view with the heading\n"
      "arrow, distance, interval and status drawn on it.\n\n"
      "--watch DIR follows a folder of incoming frames, as a camera feed: each new image file\n"
      "(png, jpg, jpeg, bmp, tif, tiff, webp, ppm, pgm; not dot-files) runs once, in name order,\n"
      "when its size and mtime have held for two polls (--poll-ms, at least 10), at once when it\n"
      "was renamed in (writers should write under a dot-name and rename), again when it failed and\n"
      "then changed; one removed before it is read prints {\"current\": ..., \"status\": \"skipped\",\n"
      "\"vanished\": ...}; a folder that goes ends the run with an error. Files there at the start\n"
      "are skipped unless --existing. With --latest it keeps up with a live camera instead: each\n"
      "time it takes the newest complete frame, skipping older ones. Watched lines also carry\n"
      "captured_unix_s (mtime), latency_s (capture to output) and skipped (frames passed over since\n"
      "the last line). Stops at SIGINT (Ctrl-C) or SIGTERM after the frame in flight.\n\n"
      "Models: --models DIR supplies what is not given one by one: its distance_head_*.pt (or\n"
      "*.pt) heads, lastmeter_config.json, heading_transform.json and a backbone\n"
      "(model.safetensors + config.json or one *.pth, in DIR or DIR/mast3r). Without\n"
      "--models the bundled release artifacts are used; they hold head c and no backbone, so\n"
      "pass --backbone and four --heads, or fetch the checkpoint and the four released heads with\n"
      "scripts/fetch-models.sh and run with --models models/mast3r (docs/models.md).\n\n"
      "What this runs, compared with the RASR paper:\n"
      "  - Heading: the paper's heading predictor is not released. phi here is either the\n"
      "    geometric estimate from the point maps (default) or the ridge baseline\n"
      "    (--heading-model, from rasr-heading fit). The released heading transform\n"
      "    (1.014 * phi + 1.2, snapped to 20 degrees) was fitted on the paper's predictor.\n"
      "  - Heads: the four released heads (scripts/fetch-models.sh fetches them; head c is\n"
      "    also bundled), or a set trained with rasr-fit --train-heads.\n"
      "  - Precision: the reference extracted its released features in fp16 autocast on a\n"
      "    GPU; rasr runs fp32 on the CPU by default. The size of that difference has not\n"
      "    been measured here; the nearest figure is the bf16 drift table of docs/performance.md\n"
      "    (--precision bf16 against fp32).\n\n"
      "Examples:\n"
      "  rasr-run --current now.jpg --goal target.jpg --models models/mast3r   (after fetch-models.sh)\n"
      "  rasr-run --current now.jpg --goal target.jpg --backbone MASt3R.pth --heads a.pt b.pt c.pt d.pt\n"
      "  rasr-run --goal target.jpg --current f001.jpg --current f002.jpg --models my_models/\n"
      "  rasr-run --goal target.jpg --watch /var/camera/frames --latest --vertical-axis 0,0,1 --models my_models/"};
  rasr::NavigatorConfig config;
  std::string goal, output, same_view = "content", models, backbone, calibration, heading_transform, heading_model, watch;
  rasr::cli::BackboneFlags backbone_flags;
  std::vector<std::string> current, heads;
  std::string overlay, aspect = "refuse";
  bool verbose = false, existing = false, latest = false;
  int poll_ms = 200;
  app.add_option("--current", current, "current view(s), image files, run in this order (repeatable)");
  app.add_option("--goal", goal, "goal view (image file), encoded once")->required();
  auto* watch_flag = app.add_option("--watch", watch, "follow this folder: run each new image file as the current view")
                         ->check(CLI::ExistingDirectory);
  app.add_flag("--existing", existing, "with --watch: also run the files already in the folder, first")->needs(watch_flag);
  app.add_flag("--latest", latest, "with --watch: always the newest complete frame, skipping older ones")->needs(watch_flag);
  app.add_option("--poll-ms", poll_ms, "with --watch: milliseconds between folder scans (10 to 3600000)")
      ->check(CLI::Range(rasr::io::min_poll_ms, rasr::io::max_poll_ms))->needs(watch_flag)->capture_default_str();
  app.add_option("--models", models, "models folder (see above; default: the bundled release folder)");
  app.add_option("--backbone", backbone, "MASt3R checkpoint: .pth, .safetensors or a Hugging Face folder");
  app.add_option("--heads", heads, "distance head checkpoints in the calibration's order (a b c d)");
  app.add_option("--calibration", calibration, "lastmeter_config.json (default: bundled release)");
  app.add_option("--heading-transform", heading_transform, "heading_transform.json (default: bundled release)");
  app.add_option("--heading-model", heading_model,
                 "ridge sin/cos heading model JSON (rasr-heading fit); default: geometric heading from the point maps");
  app.add_option("--same-view", same_view,
                 "when a frame is the goal's image: content (identical pixels), name (same file name, the dataset "
                 "rule) or off")
      ->check(CLI::IsMember({"content", "name", "off"}))
      ->capture_default_str();
  rasr::cli::add_geometric_options(app, config.geometric);
  app.add_option("--image-size", config.image_size, "long side of the network input, pixels")->capture_default_str();
  app.add_option("--threads", config.threads, "CPU threads (0: all cores)")->capture_default_str();
  rasr::cli::add_backbone_options(app, backbone_flags);
  app.add_option("--aspect", aspect,
                 "a frame of another aspect ratio than the goal's: refuse (status failed), crop (centred crop to the "
                 "goal's) or letterbox (fit inside, black border)")
      ->check(CLI::IsMember({"refuse", "crop", "letterbox"}))
      ->capture_default_str();
  app.add_option("--arrival-distance", config.arrival.max_distance_m,
                 "arrived when |distance_m| <= this (m) and the distance interval, if any, holds 0")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--min-inlier-fraction", config.min_inlier_fraction,
                 "degraded (low_inliers) below this share of points consistent with the pose fit")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--max-interval-width", config.max_interval_width_m,
                 "degraded (wide_interval) when the distance interval is wider (m); 0: never")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--overlay", overlay, "write a PNG of each frame's command into this folder (created if needed)");
  app.add_option("--out", output, "also write the JSON lines to this file (each line appended whole)");
  app.add_flag("--verbose,-v", verbose, "add candidates, bucket, regime and timings; log the models on stderr");
  bool quiet = false;
  app.add_flag("--quiet", quiet, "nothing on stderr but errors and warnings")->excludes("--verbose");
  if (auto rc = rasr::cli::parse(app, "rasr-run", argc, argv)) return *rc;
  if (quiet) rasr::io::set_log_sink(rasr::cli::quiet_sink());
  if (current.empty() && watch.empty()) {
    std::cerr << "rasr-run: usage error: give --current (one or more) or --watch DIR\n";
    return 2;
  }

  return rasr::cli::guarded("rasr-run", [&] {
    bool failed = false;
    config.models_dir = models;
    config.backbone = backbone;
    config.heads.assign(heads.begin(), heads.end());
    config.calibration = calibration;
    config.heading_transform = heading_transform;
    config.heading_model = heading_model;
    config.backbone_options = backbone_flags.options();
    // One goal, so one input size: the plain weights only other sizes need are let go.
    config.backbone_options.single_size = true;
    config.same_view = same_view == "name" ? rasr::SameView::by_name
                       : same_view == "off" ? rasr::SameView::off : rasr::SameView::by_content;
    config.aspect = aspect == "crop" ? rasr::AspectPolicy::crop
                    : aspect == "letterbox" ? rasr::AspectPolicy::letterbox : rasr::AspectPolicy::refuse;
    if (!overlay.empty()) fs::create_directories(overlay);
    if (verbose) std::cerr << "rasr-run: loading models...\n";
    rasr::Navigator nav(config);
    if (verbose) std::cerr << "rasr-run: " << nav.summary() << "\n";
    nav.set_goal(fs::path(goal));

    std::optional<rasr::LineFile> out;
    if (!output.empty()) out.emplace(output);
    auto run_frame = [&](const fs::path& frame, const rasr::WatchedFrame* watched) {
      rasr::Command cmd;
      const rasr::FrameLine line = rasr::navigate_frame(nav, frame, verbose, watched, {}, &cmd);
      // A frame that could not be read has no picture to draw on: its line says why.
      const bool readable = cmd.reasons.empty() || (cmd.reasons.front() != "image_not_found" &&
                                                    cmd.reasons.front() != "undecodable_image");
      if (!overlay.empty() && !line.vanished && readable) {
        try {
          rasr::write_command_overlay(frame, cmd, fs::path(overlay) / (frame.stem().string() + ".png"));
        } catch (const rasr::Error& e) {
          std::cerr << "rasr-run: warning: no overlay for " << frame.string() << ": " << e.what() << "\n";
        }
      }
      if (!line.ok()) std::cerr << "rasr-run: error: " << line.error << "\n";
      if (line.vanished) std::cerr << "rasr-run: skipped " << frame.string() << ": removed before it could be read\n";
      failed = failed || !line.ok();
      std::cout << line.json << std::flush;
      if (out) out->append(line.json);
      return line.ok();
    };
    for (const auto& frame : current) run_frame(frame, nullptr);

    if (!watch.empty()) {
      std::signal(SIGINT, on_interrupt);
      std::signal(SIGTERM, on_interrupt);
      if (verbose) std::cerr << "rasr-run: watching " << watch << " (Ctrl-C stops)\n";
      const std::size_t frames = rasr::watch_folder(
          watch, {existing, poll_ms, latest}, [&](const rasr::WatchedFrame& f) { return run_frame(f.path, &f); },
          [] { return interrupted != 0; });
      if (verbose) std::cerr << fmt::format("rasr-run: stopped after {} watched frames\n", frames);
    }
    return failed ? 1 : 0;
  });
}

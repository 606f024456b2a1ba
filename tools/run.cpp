// rasr-run: one image pair in, the navigation command out, as JSON on stdout.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/atomic_file.hpp"
#include "rasr/navigator.hpp"

namespace fs = std::filesystem;

namespace {

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<int>(static_cast<unsigned char>(c)));
      continue;
    }
    out += c;
  }
  return out + "\"";
}

std::string command_json(const rasr::Command& cmd, const rasr::NavigationTrace& t, const rasr::Navigator& nav,
                         bool verbose) {
  std::string j = fmt::format("{{\n  \"heading_deg\": {:.6f},\n  \"distance_m\": {:.6f}", cmd.heading_deg, cmd.distance_m);
  if (verbose) {
    j += fmt::format(",\n  \"self_pair\": {}", t.calibration.self_pair ? "true" : "false");
    if (!t.calibration.self_pair) {
      j += ",\n  \"candidates\": {";
      for (std::size_t i = 0; i < t.candidates.size(); ++i) {
        j += fmt::format("{}{}: {:.6f}", i ? ", " : "", quoted(t.head_names[i]), t.candidates[i]);
      }
      j += "}";
      j += fmt::format(",\n  \"phi_deg\": {:.6f}", t.phi);
      if (nav.config().heading_model.empty()) {
        j += fmt::format(",\n  \"geometric\": {{\"yaw_ab_deg\": {:.6f}, \"yaw_ba_deg\": {:.6f}, \"inliers_ab\": {}, "
                         "\"inliers_ba\": {}}}",
                         t.geometric.ab.yaw_deg, t.geometric.ba.yaw_deg, t.geometric.ab.inliers, t.geometric.ba.inliers);
      }
      const auto& c = t.calibration;
      j += fmt::format(",\n  \"bucket\": {},\n  \"gate\": {:.6f},\n  \"stacked_m\": {:.9f},\n  \"spread_m\": {:.9f}",
                       c.bucket, c.gate, c.stacked, c.spread);
      j += fmt::format(",\n  \"regime\": {{\"bucket\": {}, \"sign\": \"{}\", \"segment\": {}}}", c.regime.bucket,
                       c.regime.positive ? "pos" : "neg",
                       c.regime.segment ? std::to_string(*c.regime.segment) : std::string("null"));
      if (nav.calibration().decoder().enabled()) {
        j += fmt::format(",\n  \"decoder\": {{\"decoded\": {}, \"label_step\": {}}}", c.decoded ? "true" : "false",
                         c.label_step);
      }
      j += fmt::format(",\n  \"input_size\": [{}, {}]", t.input_size[0], t.input_size[1]);
    }
    j += ",\n  \"timings_s\": {";
    bool first = true;
    for (const auto& [stage, seconds] : t.timings.stages()) {
      j += fmt::format("{}\"{}\": {:.6f}", first ? "" : ", ", stage, seconds);
      first = false;
    }
    j += fmt::format(", \"total\": {:.6f}}}", t.timings.total);
  }
  return j + "\n}\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-run: the navigation command for one image pair (current view -> goal view).\n\n"
      "Runs the whole RASR pipeline (preprocessing, symmetric MASt3R inference, the 422-value\n"
      "descriptor, the distance heads, stacking, calibration, heading) and prints JSON:\n"
      "  {\"heading_deg\": ..., \"distance_m\": ...}\n"
      "heading_deg is in [-180, 180), distance_m is signed metres. --verbose adds the head\n"
      "candidates, phi, the stacker bucket, the calibration regime and per-stage timings.\n\n"
      "Models: --models DIR supplies what is not given one by one: its distance_head_*.pt (or\n"
      "*.pt) heads, lastmeter_config.json, heading_transform.json, heading_ridge.json and a\n"
      "backbone (model.safetensors + config.json or one *.pth, in DIR or DIR/mast3r). Without\n"
      "--models the bundled release artifacts are used; the release bundles one head and no\n"
      "backbone, so pass --backbone and four --heads.\n\n"
      "What this runs, compared with the RASR paper:\n"
      "  - Heading: the paper's heading predictor is not released. phi here is either the\n"
      "    geometric estimate from the point maps (default) or the ridge baseline\n"
      "    (--heading-model, from rasr-heading fit). The released heading transform\n"
      "    (1.014 * phi + 1.2, snapped to 20 degrees) was fitted on the paper's predictor.\n"
      "  - Heads: only head c is released. Heads a, b and d must come from training\n"
      "    (rasr-fit --train-heads) or from elsewhere.\n"
      "  - Precision: the reference extracted its released features in fp16 autocast on a\n"
      "    GPU; rasr runs fp32 on the CPU. The size of that difference has not been\n"
      "    measured here (see README, \"What rasr-run runs\").\n\n"
      "Examples:\n"
      "  rasr-run --current now.jpg --goal target.jpg --backbone MASt3R.pth \\\n"
      "           --heads distance_head_a.pt distance_head_b.pt distance_head_c.pt distance_head_d.pt\n"
      "  rasr-run --current a.png --goal b.png --models my_models/ --verbose"};
  rasr::NavigatorConfig config;
  std::string current, goal, output, models, backbone, calibration, heading_transform, heading_model;
  std::vector<std::string> heads;
  bool verbose = false;
  app.add_option("--current", current, "current view (image file)")->required();
  app.add_option("--goal", goal, "goal view (image file)")->required();
  app.add_option("--models", models, "models folder (see above; default: the bundled release folder)");
  app.add_option("--backbone", backbone, "MASt3R checkpoint: .pth, .safetensors or a Hugging Face folder");
  app.add_option("--heads", heads, "distance head checkpoints in the calibration's order (a b c d)");
  app.add_option("--calibration", calibration, "lastmeter_config.json (default: bundled release)");
  app.add_option("--heading-transform", heading_transform, "heading_transform.json (default: bundled release)");
  app.add_option("--heading-model", heading_model,
                 "ridge sin/cos heading model JSON (rasr-heading fit); default: geometric heading from the point maps");
  app.add_option("--image-size", config.image_size, "long side of the network input, pixels")->capture_default_str();
  app.add_option("--threads", config.threads, "CPU threads (0: all cores)")->capture_default_str();
  app.add_option("--output", output, "also write the JSON to this file (atomically)");
  app.add_flag("--verbose,-v", verbose, "add candidates, bucket, regime and timings; log the models on stderr");
  CLI11_PARSE(app, argc, argv);

  try {
    config.models_dir = models;
    config.backbone = backbone;
    config.heads.assign(heads.begin(), heads.end());
    config.calibration = calibration;
    config.heading_transform = heading_transform;
    config.heading_model = heading_model;
    if (verbose) std::cerr << "rasr-run: loading models...\n";
    const rasr::Navigator nav(config);
    if (verbose) std::cerr << "rasr-run: " << nav.summary() << "\n";
    rasr::NavigationTrace trace;
    const rasr::Command cmd = nav.navigate(fs::path(current), fs::path(goal), &trace);
    const std::string json = command_json(cmd, trace, nav, verbose);
    if (!output.empty()) rasr::io::write_file_atomically(output, json);
    std::cout << json;
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-run: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "rasr-run: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

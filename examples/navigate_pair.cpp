// The smallest program that embeds rasr: load the models once, navigate one image pair.
//
//   navigate_pair CURRENT.jpg GOAL.jpg BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE [CALIBRATION HEADING_TRANSFORM]]
//
// BACKBONE is a MASt3R checkpoint (.pth, .safetensors or a Hugging Face folder); the heads are
// the four distance-head checkpoints in the calibration's order. The calibration and heading
// transform are the released artifacts installed with rasr unless given (lastmeter_config.json,
// heading_transform.json): with every path given, no models folder is needed. With the small test model of the
// source tree:
//   navigate_pair tests/data/mast3r/image_a.png tests/data/mast3r/image_b.png  (continued:)
//       tests/data/mast3r/model.pth tests/data/heads/{hierarchical,specialist,bucket_hybrid,public_mlp}.pt 128
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/navigator/navigator.hpp"

int main(int argc, char** argv) {
  if (argc == 2 && std::string_view(argv[1]) == "--help") {
    std::printf("usage: %s CURRENT GOAL BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE [CALIBRATION HEADING_TRANSFORM]]\nThe navigation command for one image pair (rasr::Navigator), as one JSON line.\n", argv[0]);
    return 0;
  }
  if (argc != 8 && argc != 9 && argc != 11) {
    std::fprintf(stderr,
                 "usage: %s CURRENT GOAL BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D [IMAGE_SIZE [CALIBRATION HEADING_TRANSFORM]]\n",
                 argv[0]);
    return 2;
  }
  try {
    rasr::NavigatorConfig config;
    config.backbone = argv[3];
    config.heads = {argv[4], argv[5], argv[6], argv[7]};
    if (argc >= 9) config.image_size = std::atoi(argv[8]);
    if (argc == 11) {
      config.calibration = argv[9];
      config.heading_transform = argv[10];
    }
    const rasr::Navigator nav(config);  // loads and validates everything, once

    rasr::NavigationTrace trace;
    const rasr::Command cmd = nav.navigate(std::filesystem::path(argv[1]), std::filesystem::path(argv[2]), &trace);
    // status: ok, same_view or degraded (rasr/command.hpp); a navigation stack should act on ok only.
    std::printf("{\"heading_deg\": %.6f, \"distance_m\": %.6f, \"seconds\": %.3f, \"status\": \"%s\"}\n",
                cmd.heading_deg, cmd.distance_m, trace.timings.total, rasr::status_name(cmd.status));
  } catch (const std::exception& e) {  // every rasr failure (rasr::Error), with the file/key it concerns
    std::fprintf(stderr, "navigate_pair: %s\n", e.what());
    return 1;
  }
  return 0;
}

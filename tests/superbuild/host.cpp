// The host program of tests/superbuild: one pair through rasr::Navigator, every path explicit.
//   host CURRENT GOAL BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D IMAGE_SIZE CALIBRATION HEADING_TRANSFORM
// Every path is given, so no models folder is needed (a host's build has none at rasr's places).
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>

#include "rasr/navigator/navigator.hpp"
#include "rasr/version.hpp"

int main(int argc, char** argv) {
  if (argc != 11) {
    std::fprintf(stderr, "usage: %s CURRENT GOAL BACKBONE HEAD_A HEAD_B HEAD_C HEAD_D IMAGE_SIZE CALIBRATION HEADING_TRANSFORM\n", argv[0]);
    return 2;
  }
  try {
    rasr::NavigatorConfig config;
    config.backbone = argv[3];
    config.heads = {argv[4], argv[5], argv[6], argv[7]};
    config.image_size = std::atoi(argv[8]);
    config.calibration = argv[9];
    config.heading_transform = argv[10];
    const rasr::Navigator nav(config);
    const rasr::Command cmd = nav.navigate(std::filesystem::path(argv[1]), std::filesystem::path(argv[2]));
    std::printf("host (rasr %s): {\"heading_deg\": %.6f, \"distance_m\": %.6f}\n", rasr::version(), cmd.heading_deg,
                cmd.distance_m);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "host: %s\n", e.what());
    return 1;
  }
  return 0;
}

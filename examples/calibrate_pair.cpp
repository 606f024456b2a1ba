// Turns the four distance candidates and the heading estimate of one pair into a PairUAV
// command with the released RASR calibration, as a navigation stack would per frame.
//
//   calibrate_pair                      # a built-in example pair
//   calibrate_pair c1 c2 c3 c4 phi      # your own candidates (metres) and heading (degrees)
// Exit status: 0 with the command on stdout; 1 when the inputs give no command (a candidate or
// phi that is not finite); 2 for a malformed argument.
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "rasr/calibration.hpp"
#include "rasr/error.hpp"
#include "rasr/io/config.hpp"

int main(int argc, char** argv) {
  if (argc == 2 && std::string_view(argv[1]) == "--help") {
    std::printf("usage: %s [c1 c2 c3 c4 heading_deg]\nOne pair's command from four distance candidates and a heading estimate, through the\nreleased calibration (no model needed); without arguments a worked example.\n", argv[0]);
    return 0;
  }
  // Row 1 of the calibration fixture (tests/data/calibration); the reference answers -180, 92.5.
  double candidates[4] = {93.292949, 92.855721, 93.686470, 92.996151};
  double phi = 172.049531;
  if (argc == 6) {
    for (int i = 0; i < 5; ++i) {
      char* end = nullptr;
      const double v = std::strtod(argv[i + 1], &end);
      if (end == argv[i + 1] || *end != '\0') {
        std::fprintf(stderr, "%s: argument %d is not a number: '%s'\n", argv[0], i + 1, argv[i + 1]);
        return 2;
      }
      (i < 4 ? candidates[i] : phi) = v;
    }
  } else if (argc != 1) {
    std::fprintf(stderr, "usage: %s [c1 c2 c3 c4 heading_deg]\n", argv[0]);
    return 2;
  }
  try {
    // The bundled release artifacts (lastmeter_config.json + heading_transform.json).
    const rasr::Calibration calibration = rasr::io::load_release_calibration();
    rasr::Calibration::Trace trace;
    const rasr::Command cmd = calibration.command(rasr::Span<double>(candidates), phi, &trace);
    std::printf("{\"heading_deg\": %.6f, \"distance_m\": %.6f, \"status\": \"%s\", \"heading_continuous_deg\": %.6f, "
                "\"distance_continuous_m\": %.6f, \"candidate_spread_m\": %.6f, \"bucket\": %zu, \"stacked\": %.6f, "
                "\"sign\": \"%s\"}\n",
                cmd.heading_deg, cmd.distance_m, rasr::status_name(cmd.status), cmd.heading_continuous_deg,
                cmd.distance_continuous_m, cmd.candidate_spread_m, trace.bucket, trace.stacked,
                trace.regime.positive ? "pos" : "neg");
  } catch (const std::exception& e) {  // rasr::Error (a non-finite candidate: InputError) included
    std::fprintf(stderr, "calibrate_pair: %s\n", e.what());
    return 1;
  }
  return 0;
}

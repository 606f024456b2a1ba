// Turns the four distance candidates and the heading estimate of one pair into a PairUAV
// command with the released RASR calibration, as a navigation stack would per frame.
//
//   calibrate_pair                      # a built-in example pair
//   calibrate_pair c1 c2 c3 c4 phi      # your own candidates (metres) and heading (degrees)
#include <cstdio>
#include <cstdlib>

#include "rasr/calibration.hpp"
#include "rasr/error.hpp"
#include "rasr/io/config.hpp"

int main(int argc, char** argv) {
  // Row 1 of the calibration fixture (tests/data/calibration); the reference answers -180, 92.5.
  double candidates[4] = {93.292949, 92.855721, 93.686470, 92.996151};
  double phi = 172.049531;
  if (argc == 6) {
    for (int i = 0; i < 4; ++i) candidates[i] = std::strtod(argv[i + 1], nullptr);
    phi = std::strtod(argv[5], nullptr);
  } else if (argc != 1) {
    std::fprintf(stderr, "usage: %s [c1 c2 c3 c4 heading_deg]\n", argv[0]);
    return 2;
  }
  try {
    // The bundled release artifacts (lastmeter_config.json + heading_transform.json).
    const rasr::Calibration calibration = rasr::io::load_release_calibration();
    rasr::Calibration::Trace trace;
    const rasr::Command cmd = calibration.command(rasr::Span<double>(candidates), phi, &trace);
    std::printf("{\"heading_deg\": %.6f, \"distance_m\": %.6f, \"bucket\": %zu, \"stacked\": %.6f, \"sign\": \"%s\"}\n",
                cmd.heading_deg, cmd.distance_m, trace.bucket, trace.stacked, trace.regime.positive ? "pos" : "neg");
  } catch (const rasr::Error& e) {
    std::fprintf(stderr, "calibrate_pair: %s\n", e.what());
    return 1;
  }
  return 0;
}

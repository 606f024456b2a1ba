#pragma once
// The navigation command rasr produces for one (current, goal) image pair.

namespace rasr {

struct Command {
  double heading_deg = 0.0;  // in [-180, 180): direction to fly, PairUAV convention
  double distance_m = 0.0;   // signed metres along that heading
};

}  // namespace rasr

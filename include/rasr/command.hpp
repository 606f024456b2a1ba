#pragma once
// The navigation command rasr produces for one ordered pair (current view, goal view), and how
// far it can be trusted.
//
// What the numbers mean (the PairUAV convention the release was fitted on):
//  - The pair is (current, goal): the command moves the camera that took `current` toward the
//    place `goal` was taken from. Swapping the two gives another command, not its negation.
//  - heading_deg: the direction to fly relative to the current view's heading, in degrees in
//    [-180, 180). Positive turns right (clockwise seen from above), negative turns left; 0 is
//    straight ahead and -180 straight behind.
//  - distance_m: signed metres to fly along that heading after turning. Negative means fly
//    backwards along it (the goal lies behind the turned heading); 0 means stay.
//  - Both are snapped: the heading to the 20-degree grid (wrap180(20 * round(...))), the
//    distance to the 2.5 m command grid, as the release's heading transform and regime
//    calibrator do (the protocol decoder, when the calibration selects it, snaps to the PairUAV
//    label manifold heading = 4k, distance = -k/2 instead). heading_continuous_deg and
//    distance_continuous_m are the same estimates before the snap.
//  - The geometric heading (rasr/heading_estimators.hpp) is a yaw about the camera's vertical
//    axis, in the OpenCV camera frame MASt3R uses (x right, y down, z forward along the optical
//    axis). For a forward-looking camera the vertical axis is +y (0, 1, 0), the default; for a
//    nadir (straight-down) camera it is the optical axis (0, 0, 1): set
//    NavigatorConfig::geometric.vertical_axis, or --vertical-axis 0,0,1 on the tools.
//
// How far to trust it: `status`.
//  - ok: the full method ran on finite inputs.
//  - same_view: the two views are the same image (NavigatorConfig::same_view says how that is
//    decided); the command is (0, 0) and nothing was run.
//  - degraded: the command was computed, but from degraded input: non-finite descriptor values
//    were replaced (by 0 for the heads, by the training mean for a ridge heading, exactly as the
//    reference pipeline does, so the numbers still equal the file pipeline's), or the geometric
//    heading rests on too small an inlier fraction (NavigatorConfig::min_inlier_fraction).
// A command never carries a non-finite value: where one would arise the library throws
// rasr::InputError instead.
#include <cstddef>
#include <optional>

namespace rasr {

enum class CommandStatus { ok, same_view, degraded };

// "ok", "same_view", "degraded": the names rasr-run prints as "status".
constexpr const char* status_name(CommandStatus status) noexcept {
  switch (status) {
    case CommandStatus::same_view: return "same_view";
    case CommandStatus::degraded: return "degraded";
    case CommandStatus::ok: break;
  }
  return "ok";
}

struct Command {
  double heading_deg = 0.0;             // snapped, in [-180, 180): positive turns right
  double distance_m = 0.0;              // snapped, signed metres along that heading
  double heading_continuous_deg = 0.0;  // before the snap, in [-180, 180)
  double distance_continuous_m = 0.0;   // before the snap
  CommandStatus status = CommandStatus::ok;
  double candidate_spread_m = 0.0;      // population standard deviation of the distance candidates
  // Fraction of the geometric heading's valid points kept as inliers (both directions
  // together), when the heading is geometric; empty for a ridge heading or a same_view pair.
  std::optional<double> inlier_fraction;
  std::size_t replaced_values = 0;      // non-finite descriptor values replaced (see degraded)

  bool ok() const noexcept { return status == CommandStatus::ok; }

  // The command of a same-view pair: (0, 0), nothing run.
  static Command same_view() noexcept {
    Command c;
    c.status = CommandStatus::same_view;
    return c;
  }
};

}  // namespace rasr

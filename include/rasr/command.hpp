#pragma once
// The navigation command rasr produces for one ordered pair (current view, goal view), and how
// far it can be trusted.
//
// What the numbers mean: PairUAV's command space. The release was fitted on PairUAV's labels,
// and the command is a value of that space, not a metric pose:
//  - The pair is (current, goal): the command moves the camera that took `current` toward the
//    place `goal` was taken from. Swapping the two gives another command, not its negation.
//  - heading_deg: PairUAV's heading label, in degrees in [-180, 180): the turn to make relative
//    to the current view's heading. Positive turns right (clockwise seen from above), negative
//    turns left; 0 is straight ahead and -180 straight behind.
//  - distance_m: PairUAV's signed range label, in metres, to fly along that heading after
//    turning. Negative means fly backwards along it (the goal lies behind the turned heading);
//    0 means stay.
//  - Label coupling: PairUAV's labels lie on one line, heading = wrap180(4k) and range = -k/2
//    for an integer step k in [-264, 264]; a true pair's heading and range are therefore not
//    independent (k = 10 is a 40-degree right turn and 5 m backwards). rasr estimates the two
//    separately (distance heads, heading estimate) and, unless the protocol decoder is selected,
//    does not force them onto that line.
//  - What it is not: neither the yaw between the two cameras nor a metric translation vector in
//    any body frame. The geometric heading estimate (rasr/heading_estimators.hpp) is a yaw
//    between the cameras, and the heading transform maps it into the label space; the relative
//    pose itself, in REP-103 body axes (x forward, y left, z up, yaw counter-clockwise in
//    radians), is in NavigationTrace::relative_pose (rasr::heading::to_rep103).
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
// How far to trust it: `status`, `reasons`, the intervals and `arrived`.
//  - ok: the full method ran on finite inputs.
//  - same_view: the two views are the same image (NavigatorConfig::same_view says how that is
//    decided); the command is (0, 0) and nothing was run.
//  - degraded: the command was computed, but is suspect; `reasons` says why:
//    "replaced_values" (non-finite descriptor values were replaced, by 0 for the heads, by the
//    training mean for a ridge heading, exactly as the reference pipeline does, so the numbers
//    still equal the file pipeline's), "low_inliers" (the geometric pose fit explains too few of
//    the points: inlier_fraction < NavigatorConfig::min_inlier_fraction), "wide_interval" (the
//    calibrated distance interval is wider than NavigatorConfig::max_interval_width_m).
//  - failed: no command for this frame (heading and distance are 0 and mean nothing); `reasons`
//    holds one code ("undecodable_image", "image_not_found", "aspect_ratio", "fit_failed",
//    "bad_image", "non_finite") and `message` the error text. Navigator::navigate returns this
//    for a bad frame rather than throwing.
//  - cancelled: the call was stopped (stop token or deadline) before it finished; no command.
// The intervals (distance_interval_m, heading_interval_deg) are split-conformal bounds fitted by
// rasr-fit --coverage (the "intervals" entry of lastmeter_config.json): over pairs like the
// held-out ones, the true label lies inside with the stated coverage. They are empty when the
// calibration has none (the release's file) and for same_view, failed and cancelled commands.
// They bound the truth around the continuous estimates; heading_interval_deg may reach past
// +-180: read it modulo 360. A command never carries a non-finite value.
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rasr {

enum class CommandStatus { ok, same_view, degraded, failed, cancelled };

// "ok", "same_view", "degraded", "failed", "cancelled": the names rasr-run prints as "status".
constexpr const char* status_name(CommandStatus status) noexcept {
  switch (status) {
    case CommandStatus::same_view: return "same_view";
    case CommandStatus::degraded: return "degraded";
    case CommandStatus::failed: return "failed";
    case CommandStatus::cancelled: return "cancelled";
    case CommandStatus::ok: break;
  }
  return "ok";
}

// A closed interval [lo, hi].
struct Interval {
  double lo = 0.0, hi = 0.0;
  double width() const noexcept { return hi - lo; }
  bool contains(double v) const noexcept { return lo <= v && v <= hi; }
};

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
  std::optional<Interval> distance_interval_m;   // metres, around distance_continuous_m
  std::optional<Interval> heading_interval_deg;  // degrees, around heading_continuous_deg, modulo 360
  std::vector<std::string> reasons;  // degraded or failed: the codes above, in that order
  std::string message;               // failed: what went wrong, naming the frame
  bool arrived = false;              // ArrivalRule (below) holds for this command

  bool ok() const noexcept { return status == CommandStatus::ok; }
  // A command to act on: ok or degraded, with its numbers (same_view is arrival, no motion).
  bool has_motion() const noexcept { return status == CommandStatus::ok || status == CommandStatus::degraded; }

  // The command of a same-view pair: (0, 0), nothing run.
  static Command same_view() noexcept {
    Command c;
    c.status = CommandStatus::same_view;
    c.arrived = true;
    return c;
  }
  // No command: `reason` is one of the failed codes above, `message` the error text.
  static Command failed(std::string reason, std::string message) {
    Command c;
    c.status = CommandStatus::failed;
    c.reasons.push_back(std::move(reason));
    c.message = std::move(message);
    return c;
  }
  static Command cancelled() {
    Command c;
    c.status = CommandStatus::cancelled;
    return c;
  }
};

// When a command means "at the goal". A controller should stop there rather than act on a
// (0, 0) command that only rounding produced. The rule holds when all of:
//  - the status is ok (or same_view, which is arrival by definition; with allow_degraded also
//    degraded);
//  - |distance_m| <= max_distance_m (the snapped distance: 0 by default, i.e. the 2.5 m grid's
//    centre cell, |continuous distance| < 1.25 m);
//  - with require_interval_covers_zero (the default) and a distance interval: it contains 0, so
//    the calibration cannot rule out being there. Without an interval this condition is skipped.
struct ArrivalRule {
  double max_distance_m = 0.0;
  bool require_interval_covers_zero = true;
  bool allow_degraded = false;

  bool operator()(const Command& c) const noexcept {
    if (c.status == CommandStatus::same_view) return true;
    if (!(c.status == CommandStatus::ok || (allow_degraded && c.status == CommandStatus::degraded))) return false;
    if (!(std::fabs(c.distance_m) <= max_distance_m)) return false;
    if (require_interval_covers_zero && c.distance_interval_m && !c.distance_interval_m->contains(0.0)) return false;
    return true;
  }
};

}  // namespace rasr

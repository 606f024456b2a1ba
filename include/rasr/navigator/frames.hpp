#pragma once
// Frames toward a fixed goal, as rasr-run streams them (compiled in rasr::navigator): each
// frame's command as one JSON line, and a folder followed as a camera feed.
//
//   nav.set_goal(goal);
//   rasr::watch_folder("frames/", {}, [&](const rasr::WatchedFrame& f) {
//     const rasr::FrameLine line = rasr::navigate_frame(nav, f.path, false, &f);
//     std::cout << line.json;
//     return line.ok();  // false: run it again once the file changes
//   }, [] { return stop_requested; });
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

#include "rasr/export.hpp"
#include "rasr/io/frame_watch.hpp"
#include "rasr/io/line_file.hpp"
#include "rasr/navigator/navigator.hpp"

namespace rasr {

// What a verbose line shows besides the trace's own fields.
struct CommandJsonOptions {
  bool verbose = false;    // candidates, phi, bucket, regime, timings ...
  bool geometric = true;   // the heading is geometric: its two yaws and inlier counts
  bool decoder = false;    // the protocol decoder is on: whether it decoded, and the step
};

// One frame's command: {"current": ..., "heading_deg": ..., "distance_m": ..., "status": ...,
// "heading_continuous_deg", "distance_continuous_m", "candidate_spread_m", "inlier_fraction" (null
// when not geometric), "replaced_values", "distance_interval_m" and "heading_interval_deg" ([lo,
// hi], null when the calibration has none), "arrived", "reasons" ([] unless degraded)} (%.6f),
// and with `verbose` the trace (with "relative_pose_rep103" when geometric); a JSON object on
// one line, '\n'-terminated. The fields mean what rasr/command.hpp says. A failed command gives
// frame_error_json's line, a cancelled one {"current": ..., "status": "cancelled"}.
RASR_API std::string command_json(const std::string& current, const Command& command, const NavigationTrace& trace,
                         const CommandJsonOptions& options);
// {"current": ..., "status": "failed", "reasons": [reason], "error": ...} for a frame that failed.
RASR_API std::string frame_error_json(const std::string& current, const std::string& message,
                             const std::string& reason = "error");
// A JSON string literal: quotes and backslashes escaped, control characters as \u00XX.
RASR_API std::string json_quoted(const std::string& text);

struct FrameLine {
  std::string json;   // command_json, frame_error_json or the vanished frame's line
  std::string error;  // the failure's message; empty when the frame ran (or vanished)
  bool vanished = false;  // the file was gone before it could be read: skipped, not a failure
  bool ok() const { return error.empty(); }
};

// A frame found by watch_folder.
struct WatchedFrame {
  std::filesystem::path path;
  double captured_unix_s = 0;  // capture time: the file's mtime, seconds since the Unix epoch
  std::size_t skipped = 0;     // newer-than-last frames passed over before this one (latest)
};

// Seconds since the Unix epoch, now (the clock captured_unix_s is on).
RASR_API double unix_now_seconds();

// navigate(frame, call) toward the goal set on `nav`; a failed frame (or any rasr::Error)
// becomes the error line with status failed, except
// when the file is gone by then: {"current": ..., "status": "skipped", "vanished": "<reason>"},
// `vanished` set and no
// error (a camera's ring buffer removing old frames is no failure). With `watched`, the line
// also carries "captured_unix_s" (the mtime the watch saw), "latency_s" (capture to this line)
// and "skipped". `command`, when given, receives the command (failed for an error).
RASR_API FrameLine navigate_frame(const Navigator& nav, const std::filesystem::path& frame, bool verbose = false,
                         const WatchedFrame* watched = nullptr, const CallOptions& call = {},
                         Command* command = nullptr);

// The JSON-lines file of a run of frames (rasr/io/line_file.hpp).
using LineFile = io::LineFile;

// An image file by extension (png, jpg, jpeg, bmp, tif, tiff, webp, ppm, pgm; any case).
RASR_API bool is_image_file(const std::filesystem::path& path);
// The image files directly in `dir`, dot-files excepted, in name order.
RASR_API std::vector<std::filesystem::path> image_files(const std::filesystem::path& dir);

// existing, poll_ms (at least io::min_poll_ms = 10), latest: rasr/io/frame_watch.hpp.
using WatchOptions = io::FrameWatchOptions;

// Follows `dir` with an io::FrameWatch (when a frame is complete, replay and latest, the
// bounded state: rasr/io/frame_watch.hpp) and runs on_frame on each frame due. on_frame returns
// true when the frame is done, false when it failed (it did not decode, say): it then runs again
// once the file changes. should_stop is asked between frames and every 10 ms while idle; returns
// the number of frames run when it says yes. Throws rasr::InvalidArgument for a poll_ms out of
// bounds and rasr::IoError naming the folder when it is not there at the start or vanishes.
RASR_API std::size_t watch_folder(const std::filesystem::path& dir, const WatchOptions& options,
                                  const std::function<bool(const WatchedFrame&)>& on_frame,
                                  const std::function<bool()>& should_stop);
// The same with an on_frame that returns nothing: every frame counts as done.
template <class OnFrame,
          std::enable_if_t<std::is_void_v<std::invoke_result_t<OnFrame&, const WatchedFrame&>>, int> = 0>
std::size_t watch_folder(const std::filesystem::path& dir, const WatchOptions& options, OnFrame&& on_frame,
                         const std::function<bool()>& should_stop) {
  const std::function<bool(const WatchedFrame&)> done = [&](const WatchedFrame& f) {
    on_frame(f);
    return true;
  };
  return watch_folder(dir, options, done, should_stop);
}

}  // namespace rasr

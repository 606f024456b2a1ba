#pragma once
// Frames toward a fixed goal, as rasr-run streams them (compiled in rasr::navigator): each
// frame's command as one JSON line, and a folder followed as a camera feed.
//
//   nav.set_goal(goal);
//   rasr::watch_folder("frames/", {}, [&](const auto& f) { std::cout << rasr::navigate_frame(nav, f).json; },
//                      [] { return stop_requested; });
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "rasr/navigator.hpp"

namespace rasr {

// What a verbose line shows besides the trace's own fields.
struct CommandJsonOptions {
  bool verbose = false;    // candidates, phi, bucket, regime, timings ...
  bool geometric = true;   // the heading is geometric: its two yaws and inlier counts
  bool decoder = false;    // the protocol decoder is on: whether it decoded, and the step
};

// One frame's command: {"current": ..., "heading_deg": ..., "distance_m": ...} (%.6f), and with
// `verbose` the trace; a JSON object on one line, '\n'-terminated.
std::string command_json(const std::string& current, const Command& command, const NavigationTrace& trace,
                         const CommandJsonOptions& options);
// {"current": ..., "error": ...} for a frame that failed.
std::string frame_error_json(const std::string& current, const std::string& message);
// A JSON string literal: quotes and backslashes escaped, control characters as \u00XX.
std::string json_quoted(const std::string& text);

struct FrameLine {
  std::string json;   // command_json or frame_error_json
  std::string error;  // the failure's message; empty when the frame ran
  bool ok() const { return error.empty(); }
};

// navigate(frame) toward the goal set on `nav`; a rasr::Error becomes the error line.
FrameLine navigate_frame(const Navigator& nav, const std::filesystem::path& frame, bool verbose = false);

// An image file by extension (png, jpg, jpeg, bmp, tif, tiff, webp, ppm, pgm; any case).
bool is_image_file(const std::filesystem::path& path);
// The image files directly in `dir`, dot-files excepted, in name order.
std::vector<std::filesystem::path> image_files(const std::filesystem::path& dir);

struct WatchOptions {
  bool existing = false;  // also run the files already there at the start
  int poll_ms = 200;      // between scans when nothing ran
};

// Follows `dir`: runs on_frame once for each new image file, in name order, when its size (not
// zero) has stayed the same for one scan, i.e. once its writer is done. should_stop is asked
// between files and every 10 ms while idle; returns the number of frames run when it says yes.
std::size_t watch_folder(const std::filesystem::path& dir, const WatchOptions& options,
                         const std::function<void(const std::filesystem::path&)>& on_frame,
                         const std::function<bool()>& should_stop);

}  // namespace rasr

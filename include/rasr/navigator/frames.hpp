#pragma once
// Frames toward a fixed goal, as rasr-run streams them (compiled in rasr::navigator): each
// frame's command as one JSON line, and a folder followed as a camera feed.
//
//   nav.set_goal(goal);
//   rasr::watch_folder("frames/", {}, [&](const rasr::WatchedFrame& f) { std::cout << rasr::navigate_frame(nav, f.path).json; },
//                      [] { return stop_requested; });
#include <cstddef>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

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
// when not geometric), "replaced_values"} (%.6f), and with `verbose` the trace; a JSON object on
// one line, '\n'-terminated. The fields mean what rasr/command.hpp says.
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

// A frame found by watch_folder.
struct WatchedFrame {
  std::filesystem::path path;
  double captured_unix_s = 0;  // capture time: the file's mtime, seconds since the Unix epoch
  std::size_t skipped = 0;     // newer-than-last frames passed over before this one (latest)
};

// Seconds since the Unix epoch, now (the clock captured_unix_s is on).
double unix_now_seconds();

// navigate(frame) toward the goal set on `nav`; a rasr::Error becomes the error line. With
// `watched`, the line also carries "captured_unix_s", "latency_s" (capture to this line) and
// "skipped".
FrameLine navigate_frame(const Navigator& nav, const std::filesystem::path& frame, bool verbose = false,
                         const WatchedFrame* watched = nullptr);

// A file of JSON lines that grows one whole line at a time (one write(2) each, O_APPEND), so a
// reader never sees half a line and memory does not grow with the run. Replaces any file of that
// name when opened. Throws rasr::InputError naming the file when it cannot be opened or written.
class LineFile {
 public:
  explicit LineFile(const std::filesystem::path& path);
  ~LineFile();
  LineFile(const LineFile&) = delete;
  LineFile& operator=(const LineFile&) = delete;
  void append(const std::string& line);

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

// An image file by extension (png, jpg, jpeg, bmp, tif, tiff, webp, ppm, pgm; any case).
bool is_image_file(const std::filesystem::path& path);
// The image files directly in `dir`, dot-files excepted, in name order.
std::vector<std::filesystem::path> image_files(const std::filesystem::path& dir);

struct WatchOptions {
  bool existing = false;  // also take the files already there at the start
  int poll_ms = 200;      // between scans when nothing ran
  bool latest = false;    // take only the newest complete frame, skip the older ones
};

// Follows `dir`. A file is complete when its size (not zero) has stayed the same for one scan,
// i.e. its writer is done (writers should still write under a dot-name and rename it in).
//  - Replay (default): on_frame runs once for each new image file, in name order per scan.
//  - latest: each time, on_frame gets the newest complete file (by name, as cameras number
//    frames) after the last one taken; the files before it are skipped (WatchedFrame::skipped)
//    and files whose names sort before the last frame taken are never taken.
// Memory is bounded: the watch keeps state only for files still in the folder. should_stop is
// asked between files and every 10 ms while idle; returns the number of frames run when it says yes.
std::size_t watch_folder(const std::filesystem::path& dir, const WatchOptions& options,
                         const std::function<void(const WatchedFrame&)>& on_frame,
                         const std::function<bool()>& should_stop);

}  // namespace rasr

#pragma once
// A folder of incoming frames, scanned without decoding anything: which image files are complete
// and due. rasr::watch_folder (rasr/navigator/frames.hpp) runs the navigator on what scan()
// returns; this part needs no model, so it is tested on its own.
//
//   rasr::io::FrameWatch watch("frames/", {});
//   for (;;) { for (const auto& f : watch.scan().ready) run(f); sleep(poll_ms); }
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <vector>

namespace rasr::io {

// The bounds of FrameWatchOptions::poll_ms: scanning more often than every 10 ms only burns a
// core; an hour between scans is a mistake rather than a camera.
inline constexpr int min_poll_ms = 10;
inline constexpr int max_poll_ms = 3'600'000;

struct FrameWatchOptions {
  bool existing = false;  // also take the files already there at the start
  int poll_ms = 200;      // between scans when nothing is due: [min_poll_ms, max_poll_ms]
  bool latest = false;    // take only the newest complete frame, skip the older ones
};

// What a writer changes when it touches a file.
struct FileStamp {
  std::uintmax_t size = 0;
  std::int64_t mtime_ns = 0;  // last data change, ns since the Unix epoch
  std::int64_t ctime_ns = 0;  // last status change: a write sets both, a rename only this
  // Same contents as far as the watch can tell: size and mtime (ctime also moves on a rename).
  bool same_data(const FileStamp& o) const { return size == o.size && mtime_ns == o.mtime_ns; }
};

// The stamp of a regular file; false when it is gone or not a regular file.
bool stat_file(const std::filesystem::path& path, FileStamp& stamp);

// A frame due to run: complete, and not taken before (or changed since it failed).
struct ReadyFrame {
  std::filesystem::path path;
  double captured_unix_s = 0;  // capture time: its mtime when the scan found it complete
  std::size_t skipped = 0;     // latest: frames after the last one taken that this one passes over
  FileStamp stamp;             // as the scan saw it
};

struct FrameScan {
  std::vector<ReadyFrame> ready;  // in the order to run them: by name (latest: at most one)
};

// An image file by extension (png, jpg, jpeg, bmp, tif, tiff, webp, ppm, pgm; any case).
bool is_frame_file(const std::filesystem::path& path);
// The image files directly in `dir`, dot-files excepted, in name order; empty when `dir` cannot
// be listed.
std::vector<std::filesystem::path> frame_files(const std::filesystem::path& dir);

// Follows one folder. A file is complete when it is not empty and
//  - its size and mtime have held for two polls: the same at three scans in a row spanning at
//    least 2 x poll_ms (a writer that pauses longer than that is taken early: writers should
//    write under a dot-name or elsewhere and rename the frame in), or
//  - it was renamed in: its status changed after its data (ctime > mtime), so no write followed;
//    it is then complete at the first scan that sees it.
// Replay (default): every complete file not taken before, by name. latest: the newest complete
// file after the last one taken (by name, as cameras number frames); the ones between are skipped
// and counted, and names sorting before the last frame taken are never taken. A frame reported
// failed() is offered again once its size or mtime changes and it is complete again. State is
// kept only for files still in the folder, so memory stays bounded however many frames pass.
class FrameWatch {
 public:
  // Lists `dir` (its files count as old, unless options.existing). Throws rasr::InvalidArgument
  // for a poll_ms outside [min_poll_ms, max_poll_ms], rasr::IoError when `dir` is not a folder
  // that can be listed.
  FrameWatch(std::filesystem::path dir, FrameWatchOptions options);

  // One scan. Throws rasr::IoError naming the folder when it is gone (or no longer a folder, or
  // cannot be listed): a camera whose folder vanished will send nothing more.
  FrameScan scan();
  // The frame `scan` returned failed (it did not decode, say): it is due again once it changes.
  void failed(const ReadyFrame& frame);

  const FrameWatchOptions& options() const { return options_; }
  const std::filesystem::path& dir() const { return dir_; }
  std::size_t tracked() const { return files_.size(); }  // files held in memory

 private:
  using Clock = std::chrono::steady_clock;
  enum class State { waiting, taken, failed };
  struct Entry {
    FileStamp stamp;
    Clock::time_point since;  // when `stamp` was first seen
    int scans = 0;            // later scans that saw the same stamp
    State state = State::waiting;
  };
  std::vector<std::filesystem::path> list() const;
  bool complete(const Entry& e, Clock::time_point now) const;

  std::filesystem::path dir_;
  FrameWatchOptions options_;
  std::map<std::filesystem::path, Entry> files_;
  std::filesystem::path mark_;  // latest: the last frame taken (or the newest there at the start)
};

}  // namespace rasr::io

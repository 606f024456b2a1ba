#pragma once
// Progress of long work: count, rate (three significant figures) and ETA (h:mm:ss), sent as
// LogLevel::progress lines to a LogSink (rasr/log.hpp), never printed by the library itself.
// On a terminal a line goes out at most every 0.25 s (the tools' sink redraws it in place);
// otherwise one plain line per interval, 30 s by default (RASR_PROGRESS_INTERVAL=seconds), so
// Slurm logs stay short and free of carriage returns. RASR_PROGRESS=0 silences progress lines.
#include <sys/resource.h>

#include <chrono>
#include <cstdint>
#include <string>

#include "rasr/clock.hpp"  // seconds_since, for the progress lines
#include "rasr/log.hpp"

namespace rasr::io {

// The sink used where no config supplies one; empty (silent) until set. A program sets it once,
// at start-up, before starting threads that log.
void set_log_sink(LogSink sink);
const LogSink& log_sink();
// Sends `text` to `sink`, or to log_sink() when `sink` is empty; nothing when both are.
void log(const LogSink& sink, LogLevel level, std::string_view text);
inline void log(LogLevel level, std::string_view text) { log(LogSink{}, level, text); }

// "1.23", "12.3", "123", "1.23e+04": three significant figures.
std::string three_significant(double value);
// "0:00:07", "1:02:03", "27:46:40".
std::string hours_minutes_seconds(double seconds);
// The process's peak resident set so far, in bytes (getrusage's ru_maxrss): what summaries
// report as the memory one worker needs.
inline std::size_t peak_rss_bytes() {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<std::size_t>(usage.ru_maxrss) * 1024;
}

class Progress {
 public:
  // `total` may be 0 when unknown. `unit` names what is counted ("rows", "pairs", "bytes").
  Progress(std::string label, std::uint64_t total, std::string unit = "rows", LogSink sink = {});
  // Reports that `done` units are complete (monotone).
  void update(std::uint64_t done);
  // Sends the final line (count, elapsed time, rate) at LogLevel::info.
  void finish();
  double elapsed_seconds() const;
  // The progress line for `done` after `seconds` (the final form: elapsed instead of ETA).
  std::string line(std::uint64_t done, double seconds, bool final_line) const;

  // Seconds between progress lines: 0.25 on a terminal, else RASR_PROGRESS_INTERVAL or 30;
  // negative when RASR_PROGRESS=0.
  static double interval_seconds();

 private:
  std::string label_;
  std::string unit_;
  std::uint64_t total_;
  std::uint64_t done_ = 0;
  LogSink sink_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_line_;
  double interval_;
  bool finished_ = false;
};

}  // namespace rasr::io

#pragma once
// Where rasr's progress lines and warnings go. The library itself never writes to stdout or
// stderr: every message goes to a LogSink, the one a config supplies (the `log` field or
// argument of every long-running entry point: the pipeline's, io's calibrate_files, run_heads
// and merge, heading's reads and tables, fit's run_fit and head training) or else the process
// default of rasr::io::set_log_sink(), which is empty (silent) until a program installs one.
// The tools install a printing sink. rasr::Navigator logs nothing: its failures are exceptions
// and each call's details are its NavigationTrace.
#include <functional>
#include <string_view>

namespace rasr {

enum class LogLevel {
  progress,  // a progress line that replaces the previous one (count, rate, ETA)
  info,      // a line worth keeping (a stage finished, a summary)
  warning,   // something the user should look at; the work went on
};

using LogSink = std::function<void(LogLevel, std::string_view)>;

}  // namespace rasr

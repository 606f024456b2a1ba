#include "rasr/io/progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>

namespace rasr::io {

namespace {
LogSink& default_sink() {
  static LogSink sink;
  return sink;
}
}  // namespace

void set_log_sink(LogSink sink) { default_sink() = std::move(sink); }
const LogSink& log_sink() { return default_sink(); }

void log(const LogSink& sink, LogLevel level, std::string_view text) {
  const LogSink& use = sink ? sink : default_sink();
  if (use) use(level, text);
}

std::string three_significant(double value) {
  if (!std::isfinite(value)) return "0";
  const double a = std::abs(value);
  if (a >= 1e4) return fmt::format("{:.2e}", value);
  if (a >= 100 || a == 0) return fmt::format("{:.0f}", value);
  if (a >= 10) return fmt::format("{:.1f}", value);
  if (a >= 1) return fmt::format("{:.2f}", value);
  return fmt::format("{:.3g}", value);
}

std::string hours_minutes_seconds(double seconds) {
  const auto s = static_cast<long long>(std::llround(std::max(0.0, seconds)));
  return fmt::format("{}:{:02d}:{:02d}", s / 3600, static_cast<int>(s / 60 % 60), static_cast<int>(s % 60));
}

double Progress::interval_seconds() {
  if (const char* env = std::getenv("RASR_PROGRESS"); env && std::strcmp(env, "0") == 0) return -1;
  if (::isatty(STDERR_FILENO)) return 0.25;
  if (const char* env = std::getenv("RASR_PROGRESS_INTERVAL"); env && *env) {
    char* end = nullptr;
    const double v = std::strtod(env, &end);
    if (end != env && v >= 0) return v;
  }
  return 30.0;
}

Progress::Progress(std::string label, std::uint64_t total, std::string unit, LogSink sink)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      sink_(std::move(sink)),
      start_(std::chrono::steady_clock::now()),
      last_line_(start_),
      interval_(interval_seconds()) {}

double Progress::elapsed_seconds() const { return seconds_since(start_); }

std::string Progress::line(std::uint64_t done, double seconds, bool final_line) const {
  const double rate = seconds > 0 ? static_cast<double>(done) / seconds : 0.0;
  std::string text = fmt::format("{}: {} {}", label_, done, unit_);
  if (total_ > 0) {
    text += fmt::format(" of {} ({:.1f}%)", total_, 100.0 * static_cast<double>(done) / static_cast<double>(total_));
  }
  text += fmt::format(", {} {}/s", three_significant(rate), unit_);
  if (final_line) {
    text += ", " + hours_minutes_seconds(seconds);
  } else if (total_ > done && rate > 0) {
    text += ", ETA " + hours_minutes_seconds(static_cast<double>(total_ - done) / rate);
  }
  return text;
}

void Progress::update(std::uint64_t done) {
  done_ = done;
  if (interval_ < 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_line_).count() < interval_) return;
  last_line_ = now;
  log(sink_, LogLevel::progress, line(done_, elapsed_seconds(), false));
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (interval_ < 0) return;
  log(sink_, LogLevel::info, line(done_, elapsed_seconds(), true));
}

}  // namespace rasr::io

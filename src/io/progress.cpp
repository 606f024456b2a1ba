#include "rasr/io/progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace rasr::io {

bool Progress::enabled() {
  if (const char* env = std::getenv("RASR_PROGRESS"); env && *env) return std::strcmp(env, "0") != 0;
  return ::isatty(STDERR_FILENO) != 0;
}

Progress::Progress(std::string label, std::uint64_t total, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_),
      enabled_(enabled()) {}

Progress::~Progress() {
  if (!finished_ && enabled_ && done_ > 0) std::fputc('\n', stderr);
}

double Progress::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::update(std::uint64_t done) {
  done_ = done;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(250)) return;
  last_draw_ = now;
  draw(false);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  draw(true);
}

void Progress::draw(bool final_line) {
  const double seconds = elapsed_seconds();
  const double rate = seconds > 0 ? static_cast<double>(done_) / seconds : 0.0;
  std::string line = fmt::format("{}: {} {}", label_, done_, unit_);
  if (total_ > 0) line += fmt::format(" of {} ({:.1f}%)", total_, 100.0 * static_cast<double>(done_) / static_cast<double>(total_));
  line += fmt::format(", {:.0f} {}/s", rate, unit_);
  if (final_line) {
    line += fmt::format(", {:.2f} s", seconds);
  } else if (total_ > done_ && rate > 0) {
    line += fmt::format(", ETA {:.0f} s", static_cast<double>(total_ - done_) / rate);
  }
  // A terminal gets one line redrawn in place; a log gets only the final line.
  if (enabled_) {
    std::fprintf(stderr, "\r%s\033[K%s", line.c_str(), final_line ? "\n" : "");
  } else if (final_line) {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

}  // namespace rasr::io

#pragma once
// Progress of long work on stderr: count, rate and ETA, redrawn at most a few times a second,
// silent when stderr is not a terminal unless forced (so logs stay short).
#include <chrono>
#include <cstdint>
#include <string>

namespace rasr::io {

class Progress {
 public:
  // `total` may be 0 when unknown. `unit` names what is counted ("rows", "pairs", "bytes").
  Progress(std::string label, std::uint64_t total, std::string unit = "rows");
  ~Progress();
  // Reports that `done` units are complete (monotone).
  void update(std::uint64_t done);
  // Prints the final line (count, elapsed seconds, rate).
  void finish();
  double elapsed_seconds() const;

  // Progress lines are drawn when stderr is a terminal, or always when RASR_PROGRESS=1.
  static bool enabled();

 private:
  void draw(bool final_line);
  std::string label_;
  std::string unit_;
  std::uint64_t total_;
  std::uint64_t done_ = 0;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  bool finished_ = false;
  bool enabled_;
};

}  // namespace rasr::io

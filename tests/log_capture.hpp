#pragma once
// Where the library's log lines went during a call: to the sink an options struct was given, to
// the process default (rasr::io::log_sink()), or to stderr (file descriptor 2), which the library
// must never write itself.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/io/progress.hpp"

namespace rasr_test {

class LogCapture {
 public:
  std::vector<std::string> given, defaults;  // the lines that reached the given sink, the default
  std::string stderr_text;                   // what fd 2 received

  rasr::LogSink sink() {
    return [this](rasr::LogLevel, std::string_view text) { given.emplace_back(text); };
  }

  // Runs `call` with a recording default sink, a progress line at every update, and fd 2 sent
  // to a file; all three are restored after, also when `call` throws.
  template <class F>
  void run(F&& call) {
    ::setenv("RASR_PROGRESS_INTERVAL", "0", 1);
    rasr::io::set_log_sink([this](rasr::LogLevel, std::string_view text) { defaults.emplace_back(text); });
    std::fflush(stderr);
    std::FILE* file = std::tmpfile();
    const int saved = ::dup(2);
    ::dup2(::fileno(file), 2);
    try {
      call();
    } catch (...) {
      restore(saved, file);
      throw;
    }
    restore(saved, file);
  }

  // Whether some line of `lines` starts with `prefix`.
  static bool any_starts_with(const std::vector<std::string>& lines, const std::string& prefix) {
    for (const auto& line : lines)
      if (line.rfind(prefix, 0) == 0) return true;
    return false;
  }

 private:
  void restore(int saved, std::FILE* file) {
    std::fflush(stderr);
    ::dup2(saved, 2);
    ::close(saved);
    rasr::io::set_log_sink({});
    ::unsetenv("RASR_PROGRESS_INTERVAL");
    std::rewind(file);
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, file)) > 0;) stderr_text.append(buf, n);
    std::fclose(file);
  }
};

}  // namespace rasr_test

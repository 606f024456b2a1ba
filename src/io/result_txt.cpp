#include "rasr/io/result_txt.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/format.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

namespace {

// Parses text that format_fixed wrote; it is always a valid number.
double reparse(const char* begin, const char* end) {
  double value = 0;
  try_parse_double(std::string_view(begin, static_cast<std::size_t>(end - begin)), value);
  return value;
}

}  // namespace

std::string format_result_line(double heading_deg, double distance_m) {
  char text[kFixedChars];
  const double distance = reparse(text, format_fixed(text, distance_m, 9));
  const double heading = reparse(text, format_fixed(text, heading_deg, 6));
  std::string line(text, format_fixed(text, heading, 6));
  line.push_back(' ');
  line.append(text, format_fixed(text, distance, 6));
  return line;
}

std::vector<Label> load_result_txt(const fs::path& path) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(formats::open_input_file(path), &std::fclose);
  std::vector<Label> out;
  std::string line, pending;
  std::size_t number = 0;
  auto parse = [&](std::string_view text) {
    ++number;
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    const std::size_t space = text.find(' ');
    double h = 0, d = 0;
    if (space == std::string::npos || !try_parse_double(text.substr(0, space), h) ||
        !try_parse_double(text.substr(space + 1), d)) {
      throw InputError(fmt::format("{}, line {}: expected \"heading distance\", got '{}'", path.string(), number,
                                   text.substr(0, 80)));
    }
    if (!std::isfinite(h) || !std::isfinite(d)) {
      throw InputError(fmt::format("{}, line {}: heading and distance must be finite numbers, got '{}'", path.string(),
                                   number, text));
    }
    out.push_back({h, d});
  };
  std::vector<char> chunk(std::size_t{1} << 20);
  while (const std::size_t n = std::fread(chunk.data(), 1, chunk.size(), file.get())) {
    const char* p = chunk.data();
    const char* const end = p + n;
    while (const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)))) {
      if (pending.empty()) {
        parse(std::string_view(p, static_cast<std::size_t>(nl - p)));
      } else {
        pending.append(p, nl);
        parse(pending);
        pending.clear();
      }
      p = nl + 1;
    }
    pending.append(p, end);
    if (pending.size() > formats::kMaxCsvRecordBytes) {
      throw InputError(fmt::format("{}, line {}: more than {} bytes without a line end", path.string(), number + 1,
                                   formats::kMaxCsvRecordBytes));
    }
  }
  if (std::ferror(file.get())) throw IoError(path, errno, "read failed");
  if (!pending.empty()) {
    throw InputError(fmt::format("{}, line {}: torn last line (no line end): the file was cut off while being written",
                                 path.string(), number + 1));
  }
  if (out.empty()) throw InputError(fmt::format("{}: empty (no predictions): nothing to score", path.string()));
  return out;
}

}  // namespace rasr::io

#include "rasr/io/format.hpp"

#include <charconv>
#include <string>

#include "rasr/error.hpp"

namespace rasr::io {

char* format_fixed(char* out, double value, int precision) {
  if (precision < 0 || precision > kMaxFixedPrecision) {
    throw InvalidArgument("format_fixed: precision " + std::to_string(precision) + " is outside 0.." +
                          std::to_string(kMaxFixedPrecision));
  }
  // kFixedChars holds every double at these precisions, so to_chars cannot run out of room.
  return std::to_chars(out, out + kFixedChars, value, std::chars_format::fixed, precision).ptr;
}

}  // namespace rasr::io

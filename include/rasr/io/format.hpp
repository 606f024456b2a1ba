#pragma once
// Fixed-point formatting of doubles ("%.Nf"), the one path every data file rasr writes goes
// through: std::to_chars(..., std::chars_format::fixed, N), which prints the exact binary value
// rounded half to even, as printf, Python's '%.9f' and numpy do (libstdc++ 11+ implements it
// with Ryu printf, without locale or allocation).
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

namespace rasr::io {

// Room format_fixed needs for any double at precision <= kMaxFixedPrecision: sign, 309 integer
// digits, the point and the decimals.
constexpr int kMaxFixedPrecision = 17;
constexpr std::size_t kFixedChars = 1 + 309 + 1 + kMaxFixedPrecision;

// Writes the "%.<precision>f" text of `value` at `out` (no terminator) and returns the end.
// `out` needs room for kFixedChars characters; precision must be 0..kMaxFixedPrecision
// (rasr::InvalidArgument otherwise). Non-finite values print as "inf", "-inf", "nan".
char* format_fixed(char* out, double value, int precision);

// Appends the same text to `out` (std::string, fmt::memory_buffer: anything with
// append(first, last)).
template <class Buffer>
void append_fixed(Buffer& out, double value, int precision) {
  char text[kFixedChars];
  const char* begin = text;
  const char* end = format_fixed(text, value, precision);
  out.append(begin, end);
}

// The same text as a string.
inline std::string fixed_string(double value, int precision) {
  std::string out;
  append_fixed(out, value, precision);
  return out;
}

// format_fixed at one precision, remembering the texts of the values it saw last (a small
// direct-mapped cache keyed by the double's bits). Calibrated outputs are snapped to grids (2.5 m,
// 20 degrees), so a few hundred distinct values make up millions of rows; a hit is a copy. The
// text is the same as format_fixed's. Not thread-safe: one per thread.
class CachedFixed {
 public:
  explicit CachedFixed(int precision) : precision_(precision) {
    char probe[kFixedChars];
    format_fixed(probe, 0.0, precision);  // checks the precision once
  }

  // The text of `value`, valid until the next call.
  std::string_view operator()(double value) {
    std::uint64_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    Entry& e = entries_[(bits * 0x9E3779B97F4A7C15ull) >> (64 - kLogEntries)];
    if (e.size != 0 && e.bits == bits) return std::string_view(e.text, e.size);
    const char* end = format_fixed(scratch_, value, precision_);
    const auto size = static_cast<std::size_t>(end - scratch_);
    if (size > sizeof e.text) return std::string_view(scratch_, size);  // too long to keep
    std::memcpy(e.text, scratch_, size);
    e.bits = bits;
    e.size = static_cast<std::uint8_t>(size);
    return std::string_view(e.text, size);
  }

 private:
  static constexpr int kLogEntries = 9;
  struct Entry {
    std::uint64_t bits = 0;
    std::uint8_t size = 0;  // 0: empty
    char text[39];
  };
  int precision_;
  std::array<Entry, std::size_t{1} << kLogEntries> entries_{};
  char scratch_[kFixedChars];
};

// Python's repr() of a float ("0.1", "1e-05", "3.0", "nan", "-inf"): the shortest text that reads
// back to the same double, as the reference's csv module writes it.
std::string python_float(double value);

}  // namespace rasr::io

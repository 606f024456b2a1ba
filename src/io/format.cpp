#include "rasr/io/format.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <cstring>

namespace rasr::io {
namespace {

using u128 = unsigned __int128;

constexpr std::uint64_t kPow10[] = {1ull,
                                    10ull,
                                    100ull,
                                    1000ull,
                                    10000ull,
                                    100000ull,
                                    1000000ull,
                                    10000000ull,
                                    100000000ull,
                                    1000000000ull,
                                    10000000000ull,
                                    100000000000ull,
                                    1000000000000ull,
                                    10000000000000ull,
                                    100000000000000ull,
                                    1000000000000000ull,
                                    10000000000000000ull,
                                    100000000000000000ull};

char* write_u128(char* out, u128 v) {
  char digits[48];
  int n = 0;
  do {
    digits[n++] = static_cast<char>('0' + static_cast<int>(v % 10));
    v /= 10;
  } while (v != 0);
  while (n > 0) *out++ = digits[--n];
  return out;
}

char* fallback(char* out, double value, int precision) {
  return fmt::format_to(out, "{:.{}f}", value, precision);
}

}  // namespace

char* format_fixed(char* out, double value, int precision) {
  if (!std::isfinite(value) || precision < 0 || precision > 17) return fallback(out, value, precision);
  std::uint64_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  const bool negative = (bits >> 63) != 0;
  const int biased = static_cast<int>((bits >> 52) & 0x7FF);
  std::uint64_t mantissa = bits & ((std::uint64_t{1} << 52) - 1);
  int exponent;  // value = mantissa * 2^exponent
  if (biased == 0) {
    exponent = -1074;
  } else {
    mantissa |= std::uint64_t{1} << 52;
    exponent = biased - 1075;
  }
  // scaled = mantissa * 10^precision needs up to 53 + 57 = 110 bits; shifting left by
  // `exponent` must stay within 128 bits.
  const u128 scaled = static_cast<u128>(mantissa) * kPow10[precision];
  u128 units;  // round_half_even(value * 10^precision)
  if (exponent >= 0) {
    if (exponent > 17) return fallback(out, value, precision);
    units = scaled << exponent;
  } else {
    const int shift = -exponent;
    if (shift >= 127) {
      units = 0;  // |value| * 10^17 < 2^-16: rounds to zero
    } else {
      units = scaled >> shift;
      const u128 remainder = scaled - (units << shift);
      const u128 half = static_cast<u128>(1) << (shift - 1);
      if (remainder > half || (remainder == half && (units & 1) != 0)) ++units;
    }
  }
  if (negative) *out++ = '-';
  const u128 scale = kPow10[precision];
  out = write_u128(out, units / scale);
  if (precision > 0) {
    *out++ = '.';
    std::uint64_t fraction = static_cast<std::uint64_t>(units % scale);
    for (int i = precision - 1; i >= 0; --i) {
      out[i] = static_cast<char>('0' + fraction % 10);
      fraction /= 10;
    }
    out += precision;
  }
  return out;
}

}  // namespace rasr::io

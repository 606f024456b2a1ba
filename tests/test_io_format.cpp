#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "rasr/error.hpp"
#include "rasr/io/format.hpp"

namespace {
std::string fixed(double v, int p) {
  char buf[512];
  char* end = rasr::io::format_fixed(buf, v, p);
  return std::string(buf, end);
}
std::string printf_fixed(double v, int p) {
  char buf[512];
  std::snprintf(buf, sizeof buf, "%.*f", p, v);
  return buf;
}
}  // namespace

TEST_CASE("format_fixed (std::to_chars): exact values and ties") {
  CHECK(fixed(92.5, 9) == "92.500000000");
  CHECK(fixed(-180.0, 6) == "-180.000000");
  CHECK(fixed(0.0, 6) == "0.000000");
  CHECK(fixed(-0.0, 6) == "-0.000000");  // like printf and Python
  CHECK(fixed(2.5, 0) == "2");           // exact tie: half to even
  CHECK(fixed(3.5, 0) == "4");
  CHECK(fixed(0.125, 2) == "0.12");
  CHECK(fixed(0.375, 2) == "0.38");
  CHECK(fixed(1e-320, 9) == "0.000000000");  // subnormal
  CHECK(fixed(1e30, 3) == printf_fixed(1e30, 3));
  CHECK(fixed(INFINITY, 6) == printf_fixed(INFINITY, 6));
  CHECK(fixed(-INFINITY, 6) == printf_fixed(-INFINITY, 6));
  // The widest doubles fit kFixedChars.
  CHECK(fixed(-1.7976931348623157e308, rasr::io::kMaxFixedPrecision) ==
        printf_fixed(-1.7976931348623157e308, rasr::io::kMaxFixedPrecision));
  CHECK(fixed(-1.7976931348623157e308, rasr::io::kMaxFixedPrecision).size() <= rasr::io::kFixedChars);
  char buf[rasr::io::kFixedChars];
  CHECK_THROWS_AS(rasr::io::format_fixed(buf, 1.0, rasr::io::kMaxFixedPrecision + 1), rasr::InvalidArgument);
  CHECK_THROWS_AS(rasr::io::format_fixed(buf, 1.0, -1), rasr::InvalidArgument);
}

TEST_CASE("format_fixed agrees with printf on random doubles") {
  std::mt19937_64 rng(7);
  std::size_t mismatches = 0;
  for (int i = 0; i < 200000; ++i) {
    double v;
    if (i % 3 == 0) {
      const std::uint64_t bits = rng();
      std::memcpy(&v, &bits, sizeof v);
      if (!std::isfinite(v)) continue;
    } else if (i % 3 == 1) {
      v = std::ldexp(static_cast<double>(rng() >> 11), -static_cast<int>(rng() % 64)) * ((rng() & 1) ? -1.0 : 1.0);
    } else {
      v = static_cast<double>(static_cast<long>(rng() % 2000000) - 1000000) * 0.0000005;
    }
    const int p = static_cast<int>(rng() % 18);
    if (fixed(v, p) != printf_fixed(v, p) && mismatches++ < 5) FAIL_CHECK(v << " p=" << p << ": " << fixed(v, p));
  }
  CHECK(mismatches == 0);
}

TEST_CASE("numbers are written as Python's repr()", "[format]") {
  CHECK(rasr::io::python_float(0.1) == "0.1");
  CHECK(rasr::io::python_float(1e-05) == "1e-05");
  CHECK(rasr::io::python_float(3.0) == "3.0");
  CHECK(rasr::io::python_float(1e16) == "1e+16");
  CHECK(rasr::io::python_float(1e15) == "1000000000000000.0");
  CHECK(rasr::io::python_float(123456789.125) == "123456789.125");
  CHECK(rasr::io::python_float(-0.0) == "-0.0");
  CHECK(rasr::io::python_float(0.0001) == "0.0001");
  CHECK(rasr::io::python_float(2.5e-7) == "2.5e-07");
  CHECK(rasr::io::python_float(1.5e300) == "1.5e+300");
  CHECK(rasr::io::python_float(0.04979900270700455) == "0.04979900270700455");
  CHECK(rasr::io::python_float(100.0) == "100.0");
  CHECK(rasr::io::python_float(5e-324) == "5e-324");
  CHECK(rasr::io::python_float(std::numeric_limits<double>::quiet_NaN()) == "nan");
  CHECK(rasr::io::python_float(-std::numeric_limits<double>::infinity()) == "-inf");
}

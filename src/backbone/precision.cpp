// Precision names and the CPU check for bf16 (cpuid/xgetbv; no LibTorch here).
#include <cpuid.h>

#include <cstdint>
#include <string>

#include <fmt/format.h>

#include "rasr/backbone.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone {

const char* to_string(Precision precision) noexcept { return precision == Precision::bf16 ? "bf16" : "fp32"; }

Precision parse_precision(const std::string& text) {
  if (text == "fp32") return Precision::fp32;
  if (text == "bf16") return Precision::bf16;
  throw InvalidArgument(fmt::format("precision '{}' is not one of fp32, bf16", text));
}

CpuFeatures CpuFeatures::detect() {
  CpuFeatures f;
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(0, &a, &b, &c, &d)) return f;
  const unsigned max_leaf = a;
  if (!__get_cpuid(1, &a, &b, &c, &d)) return f;
  const bool osxsave = (c >> 27) & 1u;
  if (osxsave) {
    std::uint32_t lo = 0, hi = 0;
    __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
    // SSE, AVX, opmask, ZMM_Hi256 and Hi16_ZMM state enabled by the OS.
    f.os_avx512 = (lo & 0xE6u) == 0xE6u;
  }
  if (max_leaf < 7) return f;
  __get_cpuid_count(7, 0, &a, &b, &c, &d);
  f.avx512f = (b >> 16) & 1u;
  f.avx512dq = (b >> 17) & 1u;
  f.avx512bw = (b >> 30) & 1u;
  f.avx512vl = (b >> 31) & 1u;
  f.amx_bf16 = (d >> 22) & 1u;
  const unsigned subleaves = a;
  if (subleaves >= 1) {
    __get_cpuid_count(7, 1, &a, &b, &c, &d);
    f.avx512_bf16 = (a >> 5) & 1u;
  }
  return f;
}

bool CpuFeatures::bf16() const noexcept {
  return os_avx512 && avx512f && avx512bw && avx512vl && avx512dq && (avx512_bf16 || amx_bf16);
}

std::string CpuFeatures::summary() const {
  std::string s;
  const std::pair<const char*, bool> all[] = {{"avx512f", avx512f},         {"avx512bw", avx512bw},
                                              {"avx512vl", avx512vl},       {"avx512dq", avx512dq},
                                              {"os-avx512", os_avx512},     {"avx512_bf16", avx512_bf16},
                                              {"amx_bf16", amx_bf16}};
  for (const auto& [name, present] : all)
    if (present) s += (s.empty() ? "" : " ") + std::string(name);
  return s.empty() ? "none of avx512f/bw/vl/dq, avx512_bf16, amx_bf16" : s;
}

void require_precision(Precision precision, const CpuFeatures& cpu) {
  if (precision != Precision::bf16 || cpu.bf16()) return;
  throw ConfigError(fmt::format(
      "precision bf16 needs a CPU with AVX512-BF16 or AMX-BF16 (and AVX-512 F/BW/VL/DQ enabled by the OS); this "
      "CPU has: {}. bf16 is not emulated: use precision fp32", cpu.summary()));
}

}  // namespace rasr::backbone

#pragma once
// The x86 features that native bf16 inference depends on, from cpuid (and xgetbv for the OS's
// AVX-512 state). Header-only and torch-free, so that the backbone's precision check
// (backbone::require_precision) and the tools' `--version` line (rasr_cli) read the same bits.
// On other architectures every feature is absent.
#include <cstdint>
#include <string>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

namespace rasr {

struct CpuFeatures {
  bool avx512f = false, avx512bw = false, avx512vl = false, avx512dq = false;
  bool os_avx512 = false;  // the OS saves the AVX-512 registers
  bool avx512_bf16 = false, amx_bf16 = false;

  static CpuFeatures detect();
  // Native bf16 matmuls: AVX512-BF16 or AMX-BF16, with AVX-512 usable.
  bool bf16() const noexcept {
    return os_avx512 && avx512f && avx512bw && avx512vl && avx512dq && (avx512_bf16 || amx_bf16);
  }
  // "avx512f avx512bw ... avx512_bf16" (the ones present).
  std::string summary() const;
};

inline CpuFeatures CpuFeatures::detect() {
  CpuFeatures f;
#if defined(__x86_64__) || defined(__i386__)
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
#endif
  return f;
}

inline std::string CpuFeatures::summary() const {
  std::string s;
  const std::pair<const char*, bool> all[] = {{"avx512f", avx512f},     {"avx512bw", avx512bw},
                                              {"avx512vl", avx512vl},   {"avx512dq", avx512dq},
                                              {"os-avx512", os_avx512}, {"avx512_bf16", avx512_bf16},
                                              {"amx_bf16", amx_bf16}};
  for (const auto& [name, present] : all)
    if (present) s += (s.empty() ? "" : " ") + std::string(name);
  return s.empty() ? "none of avx512f/bw/vl/dq, avx512_bf16, amx_bf16" : s;
}

}  // namespace rasr

#pragma once
// The kernel choice under the distance heads (rasr/heads.hpp): which matrix-product kernel runs,
// chosen at run time, and the process-wide switch that forces one. The kernels themselves (the
// register-blocked AVX2/FMA GEMM tile y = x W^T + b over panel-packed weights, the vectorised
// exp / erf behind SiLU and the exact GELU) are in rasr/heads/detail/avx2_fma.hpp; they are
// tested on their own (tests/test_heads_kernel.cpp: GEMM against a scalar oracle, exp8/erf8
// against std::exp/erf).
#include <atomic>
#include <string>

#include <Eigen/Core>

#include "rasr/heads/detail/avx2_fma.hpp"

namespace rasr::heads {

// Matrix-product kernels. Eigen's products are compiled for the build's baseline ISA (SSE2 on
// x86-64 by default), which caps a core at about half its float throughput; on CPUs with AVX2
// and FMA a register-blocked kernel (6 rows x 16 outputs per tile) is selected at run time, so
// the same binary runs everywhere and uses the wide units where they exist.
enum class Kernel { automatic, eigen, avx2_fma };

namespace detail {
inline std::atomic<Kernel>& kernel_setting() {
  static std::atomic<Kernel> setting{Kernel::automatic};
  return setting;
}
}  // namespace detail

// Forces a kernel (benchmarks, tests); automatic picks AVX2/FMA when the CPU has it.
inline void set_kernel(Kernel k) { detail::kernel_setting().store(k); }
inline Kernel active_kernel() {
  const Kernel k = detail::kernel_setting().load();
  const bool fma = detail::cpu_has_avx2_fma();
  if (k == Kernel::eigen || !fma) return Kernel::eigen;
  return Kernel::avx2_fma;
}
// What active_kernel() runs on this CPU, for reports (benchmarks, the navigator's trace):
// "avx2_fma", or "eigen" with why (portable: the CPU has no AVX2/FMA, or forced by set_kernel).
inline std::string kernel_report() {
  if (active_kernel() == Kernel::avx2_fma) return "avx2_fma";
  return detail::cpu_has_avx2_fma() ? "eigen (set_kernel)" : "eigen (portable: no AVX2/FMA on this CPU)";
}
inline const char* kernel_name(Kernel k) {
  switch (k) {
    case Kernel::automatic: return "automatic";
    case Kernel::eigen: return "eigen";
    case Kernel::avx2_fma: return "avx2_fma";
  }
  return "?";
}

}  // namespace rasr::heads

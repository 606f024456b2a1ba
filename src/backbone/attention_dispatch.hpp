#pragma once
// Which attention kernels run on this CPU: AVX-512F / AVX512-BF16 probed once, the softmax's exp
// row and RoPE's rotation chosen per call, and whether rasr's products serve a (type, head_dim).
// Internal linkage, included by attention.cpp alone (after attention_kernels.hpp).
#include <cstdint>
#include <type_traits>

#include "attention_kernels.hpp"
#include "onednn.hpp"
#include "rasr/cpu_features.hpp"

namespace rasr::backbone::attention {
namespace {

bool has_avx512f() {
  static const bool has = [] {
    const CpuFeatures cpu = CpuFeatures::detect();
    return cpu.os_avx512 && cpu.avx512f;
  }();
  return has;
}

bool has_avx512_bf16() {
  const CpuFeatures cpu = CpuFeatures::detect();
  return has_avx512f() && cpu.avx512bw && cpu.avx512vl && cpu.avx512_bf16;
}

using ExpRow = float (*)(float*, std::int64_t);
struct ExpRowKernel {
  ExpRow run;
  const char* name;  // for reports (backbone::attention_kernel)
};
ExpRowKernel exp_row_kernel() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (has_avx512f()) return {exp_row_avx512, "avx512"};
  if (::rasr::detail::cpu_has_avx2_fma()) return {exp_row_avx2, "avx2"};
#endif
  return {exp_row_scalar, "portable"};
}

template <class T>
void rotate(const T* x, std::int64_t stride, std::int64_t tokens, std::int64_t hd, const Rotary& rope, T* out) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if constexpr (std::is_same<T, float>::value) {
    static const bool avx2 = ::rasr::detail::cpu_has_avx2_fma();
    if (avx2 && rope.cos && hd % 32 == 0) return rotate_rows_avx2(x, stride, tokens, hd, rope, out);
  } else {
    static const bool bf16 = has_avx512_bf16();
    if (bf16 && rope.cos && hd % 64 == 0) return rotate_rows_bf16_avx512(x, stride, tokens, hd, rope, out);
  }
#endif
  rotate_rows(x, stride, tokens, hd, rope, out);
}

bool rasr_products_for(onednn::Type type, std::int64_t head_dim) {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (head_dim % kLanes) return false;
  if (type == onednn::Type::bf16) {
    static const bool bf16 = has_avx512_bf16();
    return bf16;
  }
  return has_avx512f();
#else
  (void)type;
  (void)head_dim;
  return false;
#endif
}

}  // namespace
}  // namespace rasr::backbone::attention

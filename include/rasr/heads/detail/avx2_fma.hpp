#pragma once
// The distance heads' AVX2/FMA kernels, used through rasr/heads_kernel.hpp: the CPU check, the
// register-blocked GEMM tile y = x W^T + b over panel-packed weights, and the vectorised exp / erf
// behind SiLU and the exact GELU. Header-only so that the heads' loops inline them; each function
// is compiled for AVX2/FMA alone (target attributes) and runs only after the run-time check.
#include <algorithm>
#include <cstddef>
#include <vector>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

#include <Eigen/Core>

#include "rasr/detail/avx2_exp.hpp"

namespace rasr::heads {

using Index = Eigen::Index;

namespace detail {

using ::rasr::detail::cpu_has_avx2_fma;  // shared with the backbone (rasr/detail/avx2_exp.hpp)

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define RASR_HEADS_FMA_KERNEL 1

constexpr Index kPanel = 16;  // outputs per packed weight panel (two 8-float registers)

// W^T in panels of kPanel outputs (k-major inside a panel) and the bias padded to whole panels:
// the layout fma_gemm_bias reads. `weight` is PyTorch's (out, in) row-major layout, i.e. the
// column-major in x out matrix W^T; padding outputs are zero.
inline void pack_panels(const float* weight, const float* bias, Index in, Index out, std::vector<float>& packed,
                        std::vector<float>& packed_bias) {
  const Index panels = (out + kPanel - 1) / kPanel;
  packed.assign(static_cast<std::size_t>(panels * kPanel * in), 0.0f);
  packed_bias.assign(static_cast<std::size_t>(panels * kPanel), 0.0f);
  for (Index j = 0; j < out; ++j) {
    const Index p = j / kPanel, c = j % kPanel;
    packed_bias[static_cast<std::size_t>(j)] = bias[j];
    for (Index k = 0; k < in; ++k) packed[static_cast<std::size_t>((p * in + k) * kPanel + c)] = weight[j * in + k];
  }
}

// Writes one tile row; a partial panel (the layer's last) goes through a buffer.
__attribute__((target("avx2,fma"))) inline void store_tile_row(float* y, __m256 a0, __m256 a1, Index cols) {
  if (cols == kPanel) {
    _mm256_storeu_ps(y, a0);
    _mm256_storeu_ps(y + 8, a1);
  } else {
    alignas(32) float tmp[kPanel];
    _mm256_store_ps(tmp, a0);
    _mm256_store_ps(tmp + 8, a1);
    for (Index c = 0; c < cols; ++c) y[c] = tmp[c];
  }
}

// One row of a tile, one k: (lo | hi) += *x * (w0 | w1). Always inlined, so that the
// accumulators passed by reference stay in registers.
__attribute__((target("avx2,fma"), always_inline)) inline void fma_tile_row(const float* x, __m256 w0, __m256 w1,
                                                                            __m256& lo, __m256& hi) {
  const __m256 xb = _mm256_broadcast_ss(x);
  lo = _mm256_fmadd_ps(xb, w0, lo);
  hi = _mm256_fmadd_ps(xb, w1, hi);
}

// y[r, 0..cols) = bias + sum_k x[r, k] * panel[k, 0..16) for R rows (R < 6: the block's tail).
template <int R>
__attribute__((target("avx2,fma"))) inline void fma_tile(const float* x, Index ldx, const float* panel,
                                                         Index in, const float* bias, float* y, Index ldy,
                                                         Index cols) {
  __m256 acc0[R], acc1[R];
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  for (int r = 0; r < R; ++r) {
    acc0[r] = b0;
    acc1[r] = b1;
  }
  for (Index k = 0; k < in; ++k) {
    const __m256 w0 = _mm256_loadu_ps(panel + kPanel * k), w1 = _mm256_loadu_ps(panel + kPanel * k + 8);
    for (int r = 0; r < R; ++r) {
      const __m256 xb = _mm256_broadcast_ss(x + r * ldx + k);
      acc0[r] = _mm256_fmadd_ps(xb, w0, acc0[r]);
      acc1[r] = _mm256_fmadd_ps(xb, w1, acc1[r]);
    }
  }
  for (int r = 0; r < R; ++r) store_tile_row(y + r * ldy, acc0[r], acc1[r], cols);
}

// The main 6 x 16 tile: twelve named accumulators so that they stay in registers (an array
// indexed in the store loop makes GCC keep them in memory).
template <>
__attribute__((target("avx2,fma"))) inline void fma_tile<6>(const float* x, Index ldx, const float* panel,
                                                            Index in, const float* bias, float* y, Index ldy,
                                                            Index cols) {
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  __m256 a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1;
  __m256 a30 = b0, a31 = b1, a40 = b0, a41 = b1, a50 = b0, a51 = b1;
  const float *x0 = x, *x1 = x + ldx, *x2 = x + 2 * ldx, *x3 = x + 3 * ldx, *x4 = x + 4 * ldx,
              *x5 = x + 5 * ldx;
  for (Index k = 0; k < in; ++k) {
    const __m256 w0 = _mm256_loadu_ps(panel + kPanel * k), w1 = _mm256_loadu_ps(panel + kPanel * k + 8);
    fma_tile_row(x0 + k, w0, w1, a00, a01);
    fma_tile_row(x1 + k, w0, w1, a10, a11);
    fma_tile_row(x2 + k, w0, w1, a20, a21);
    fma_tile_row(x3 + k, w0, w1, a30, a31);
    fma_tile_row(x4 + k, w0, w1, a40, a41);
    fma_tile_row(x5 + k, w0, w1, a50, a51);
  }
  store_tile_row(y, a00, a01, cols);
  store_tile_row(y + ldy, a10, a11, cols);
  store_tile_row(y + 2 * ldy, a20, a21, cols);
  store_tile_row(y + 3 * ldy, a30, a31, cols);
  store_tile_row(y + 4 * ldy, a40, a41, cols);
  store_tile_row(y + 5 * ldy, a50, a51, cols);
}

// Rows outer, panels inner: a 6-row tile of x stays in L1 while the packed weights (a few
// hundred KB) stream from L2.
template <int R>
__attribute__((target("avx2,fma"))) inline void fma_row_tile(const float* x, Index ldx, const float* packed,
                                                             const float* bias, Index in, Index out, float* y,
                                                             Index ldy) {
  for (Index p = 0; p * kPanel < out; ++p) {
    fma_tile<R>(x, ldx, packed + p * kPanel * in, in, bias + p * kPanel, y + p * kPanel, ldy,
                std::min(kPanel, out - p * kPanel));
  }
}

// y[r, 0..out) = bias + x[r, 0..in) W^T for every row, from pack_panels' layout; y has stride ldy.
__attribute__((target("avx2,fma"))) inline void fma_gemm_bias(const float* x, Index rows, Index ldx,
                                                              const float* packed, const float* bias,
                                                              Index in, Index out, float* y, Index ldy) {
  Index r = 0;
  for (; r + 6 <= rows; r += 6) fma_row_tile<6>(x + r * ldx, ldx, packed, bias, in, out, y + r * ldy, ldy);
  const float* xr = x + r * ldx;
  float* yr = y + r * ldy;
  switch (rows - r) {
    case 5: fma_row_tile<5>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 4: fma_row_tile<4>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 3: fma_row_tile<3>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 2: fma_row_tile<2>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    case 1: fma_row_tile<1>(xr, ldx, packed, bias, in, out, yr, ldy); break;
    default: break;
  }
}

// exp8: shared with the backbone's attention softmax (rasr/detail/avx2_exp.hpp).
using ::rasr::detail::exp8;

// erf(x) for 8 floats: the same 13/8-degree rational interpolant as Eigen's float erf.
__attribute__((target("avx2,fma"))) inline __m256 erf8(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-4.0f)), _mm256_set1_ps(4.0f));
  const __m256 x2 = _mm256_mul_ps(x, x);
  __m256 p = _mm256_fmadd_ps(x2, _mm256_set1_ps(-2.72614225801306e-10f), _mm256_set1_ps(2.77068142495902e-08f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.10102402082508e-06f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-5.69250639462346e-05f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-7.34990630326855e-04f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.95459980854025e-03f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-1.60960333262415e-02f));
  p = _mm256_mul_ps(x, p);
  __m256 q = _mm256_fmadd_ps(x2, _mm256_set1_ps(-1.45660718464996e-05f), _mm256_set1_ps(-2.13374055278905e-04f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.68282697438203e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-7.37332916720468e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.42647390514189e-02f));
  return _mm256_div_ps(p, q);
}

// In place over n floats; the tail (n % 8) goes through a padded register.
template <class F>
__attribute__((target("avx2,fma"))) inline void map8(float* v, Index n, F f) {
  Index i = 0;
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(v + i, f(_mm256_loadu_ps(v + i)));
  if (i < n) {
    alignas(32) float tmp[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    for (Index j = i; j < n; ++j) tmp[j - i] = v[j];
    _mm256_store_ps(tmp, f(_mm256_load_ps(tmp)));
    for (Index j = i; j < n; ++j) v[j] = tmp[j - i];
  }
}

struct Silu8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const {
    const __m256 e = exp8(_mm256_sub_ps(_mm256_setzero_ps(), x));
    return _mm256_div_ps(x, _mm256_add_ps(_mm256_set1_ps(1.0f), e));
  }
};
struct Gelu8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const {
    const __m256 e = erf8(_mm256_mul_ps(x, _mm256_set1_ps(0.70710678118654752440f)));
    return _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), x), _mm256_add_ps(_mm256_set1_ps(1.0f), e));
  }
};
__attribute__((target("avx2,fma"))) inline void silu8(float* v, Index n) { map8(v, n, Silu8{}); }
__attribute__((target("avx2,fma"))) inline void gelu8(float* v, Index n) { map8(v, n, Gelu8{}); }
#endif

}  // namespace detail
}  // namespace rasr::heads

#pragma once
// The attention kernels (attention.hpp): bf16 load and store, RoPE's rotation of a head's rows,
// the softmax's exp rows (portable, AVX2, AVX-512) and rasr's AVX-512 micro-kernels for the two
// products (key panels, register tiles, fp32 FMA and bf16 VDPBF16PS). Internal linkage: included
// by attention.cpp alone, so that they compile and inline into its driver as one translation unit
// (the tiles are templates the per-head loop instantiates), with attention.cpp's flags; the
// AVX-512 and AVX2 code is selected per function by target attributes, at run time by
// attention_dispatch.hpp.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "attention.hpp"
#include "rasr/detail/avx2_exp.hpp"

namespace rasr::backbone::attention {
namespace {

inline float load(const float* p) { return *p; }
inline float load(const std::uint16_t* p) {
  const std::uint32_t bits = static_cast<std::uint32_t>(*p) << 16;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}
inline void store(float* p, float f) { *p = f; }
// Round to nearest even, as oneDNN's and LibTorch's conversions do; NaN stays NaN.
inline void store(std::uint16_t* p, float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  if ((bits & 0x7fffffffu) > 0x7f800000u) {
    *p = static_cast<std::uint16_t>((bits >> 16) | 0x40u);
    return;
  }
  bits += 0x7fffu + ((bits >> 16) & 1u);
  *p = static_cast<std::uint16_t>(bits >> 16);
}

// tokens rows of one head (rows `stride` apart) into a dense (tokens, hd) buffer, rotated by
// the RoPE tables when there are some: the same product-sum per channel as the unfused route.
template <class T>
void rotate_rows(const T* x, std::int64_t stride, std::int64_t tokens, std::int64_t hd, const Rotary& rope, T* out) {
  const std::int64_t q = hd / 4;
  for (std::int64_t t = 0; t < tokens; ++t) {
    const T* xr = x + t * stride;
    T* o = out + t * hd;
    if (!rope.cos) {
      std::memcpy(o, xr, sizeof(T) * static_cast<std::size_t>(hd));
      continue;
    }
    const float* c = rope.cos + t * hd;
    const float* s = rope.sin_signed + t * hd;
    // Quarters 0,1 of each half swap places: swapped(x)[j] = x[j +- q].
    for (std::int64_t half = 0; half < hd; half += 2 * q) {
      for (std::int64_t j = half; j < half + q; ++j) store(o + j, load(xr + j) * c[j] + load(xr + j + q) * s[j]);
      for (std::int64_t j = half + q; j < half + 2 * q; ++j)
        store(o + j, load(xr + j) * c[j] + load(xr + j - q) * s[j]);
    }
  }
}

// The softmax's numerators in place, row[j] = exp(row[j] - max(row)); returns their sum. oneDNN's
// softmax primitive took two thirds of a score product's time per block; this is one pass for
// the maximum and one for exp and the sum, and the division moves to the (head_dim-wide) output.
float exp_row_scalar(float* row, std::int64_t m) {
  float top = row[0];
  for (std::int64_t j = 1; j < m; ++j) top = std::max(top, row[j]);
  float sum = 0;
  for (std::int64_t j = 0; j < m; ++j) sum += (row[j] = std::exp(row[j] - top));
  return sum;
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
__attribute__((target("avx2,fma"))) float exp_row_avx2(float* row, std::int64_t m) {
  std::int64_t j = 0;
  __m256 vmax = _mm256_set1_ps(-INFINITY);
  for (; j + 8 <= m; j += 8) vmax = _mm256_max_ps(vmax, _mm256_loadu_ps(row + j));
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, vmax);
  float top = lanes[0];
  for (int l = 1; l < 8; ++l) top = std::max(top, lanes[l]);
  for (; j < m; ++j) top = std::max(top, row[j]);
  const __m256 shift = _mm256_set1_ps(top);
  __m256 acc = _mm256_setzero_ps();
  for (j = 0; j + 8 <= m; j += 8) {
    const __m256 e = ::rasr::detail::exp8(_mm256_sub_ps(_mm256_loadu_ps(row + j), shift));
    _mm256_storeu_ps(row + j, e);
    acc = _mm256_add_ps(acc, e);
  }
  _mm256_store_ps(lanes, acc);
  float sum = 0;
  for (int l = 0; l < 8; ++l) sum += lanes[l];
  for (; j < m; ++j) sum += (row[j] = std::exp(row[j] - top));
  return sum;
}

// GCC 12's AVX-512 intrinsics warn of their own _mm512_undefined_ps() (GCC bug 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

// Half the instructions of the AVX2 row on a CPU with AVX-512.
__attribute__((target("avx512f"))) float exp_row_avx512(float* row, std::int64_t m) {
  std::int64_t j = 0;
  __m512 vmax = _mm512_set1_ps(-INFINITY);
  for (; j + 16 <= m; j += 16) vmax = _mm512_max_ps(vmax, _mm512_loadu_ps(row + j));
  // Lanes through memory: GCC 12's _mm512_reduce_* warn of uninitialised values inside them.
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, vmax);
  float top = lanes[0];
  for (int l = 1; l < 16; ++l) top = std::max(top, lanes[l]);
  for (; j < m; ++j) top = std::max(top, row[j]);
  const __m512 shift = _mm512_set1_ps(top);
  __m512 acc = _mm512_setzero_ps();
  for (j = 0; j + 16 <= m; j += 16) {
    const __m512 e = ::rasr::detail::exp16(_mm512_sub_ps(_mm512_loadu_ps(row + j), shift));
    _mm512_storeu_ps(row + j, e);
    acc = _mm512_add_ps(acc, e);
  }
  _mm512_store_ps(lanes, acc);
  float sum = 0;
  for (int l = 0; l < 16; ++l) sum += lanes[l];
  for (; j < m; ++j) sum += (row[j] = std::exp(row[j] - top));
  return sum;
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

// rotate_rows for fp32 when a quarter is whole AVX2 registers (head_dim % 32 == 0: 64 in MASt3R).
__attribute__((target("avx2,fma"))) void rotate_rows_avx2(const float* x, std::int64_t stride, std::int64_t tokens,
                                                          std::int64_t hd, const Rotary& rope, float* out) {
  const std::int64_t q = hd / 4;
  for (std::int64_t t = 0; t < tokens; ++t) {
    const float* xr = x + t * stride;
    const float* c = rope.cos + t * hd;
    const float* s = rope.sin_signed + t * hd;
    float* o = out + t * hd;
    for (std::int64_t half = 0; half < hd; half += 2 * q)
      for (std::int64_t j = half; j < half + q; j += 8) {
        const __m256 a = _mm256_loadu_ps(xr + j), b = _mm256_loadu_ps(xr + j + q);
        _mm256_storeu_ps(o + j, _mm256_fmadd_ps(b, _mm256_loadu_ps(s + j), _mm256_mul_ps(a, _mm256_loadu_ps(c + j))));
        _mm256_storeu_ps(o + j + q,
                         _mm256_fmadd_ps(a, _mm256_loadu_ps(s + j + q), _mm256_mul_ps(b, _mm256_loadu_ps(c + j + q))));
      }
  }
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
// bf16 operands run only on CPUs with AVX512-BF16 (or AMX, which comes with it): there the
// rounding of RoPE's output and of the softmax's weights is one instruction per 16 values.
// VCVTNEPS2BF16 rounds to nearest even, as store() does.
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) inline void store16(std::uint16_t* p, __m512 v) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), reinterpret_cast<__m256i>(_mm512_cvtneps_pbh(v)));
}
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) inline __m512 load16(const std::uint16_t* p) {
  const __m512i wide = _mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  return _mm512_castsi512_ps(_mm512_slli_epi32(wide, 16));
}

__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) void scale_to_bf16_avx512(const float* x, float factor,
                                                                                        std::int64_t n,
                                                                                        std::uint16_t* out) {
  const __m512 f = _mm512_set1_ps(factor);
  std::int64_t j = 0;
  for (; j + 16 <= n; j += 16) store16(out + j, _mm512_mul_ps(_mm512_loadu_ps(x + j), f));
  for (; j < n; ++j) store(out + j, x[j] * factor);
}

// rotate_rows for bf16 when a quarter is 16 values (head_dim 64 in MASt3R).
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) void rotate_rows_bf16_avx512(
    const std::uint16_t* x, std::int64_t stride, std::int64_t tokens, std::int64_t hd, const Rotary& rope,
    std::uint16_t* out) {
  const std::int64_t q = hd / 4;
  for (std::int64_t t = 0; t < tokens; ++t) {
    const std::uint16_t* xr = x + t * stride;
    const float* c = rope.cos + t * hd;
    const float* s = rope.sin_signed + t * hd;
    std::uint16_t* o = out + t * hd;
    for (std::int64_t half = 0; half < hd; half += 2 * q)
      for (std::int64_t j = half; j < half + q; j += 16) {
        const __m512 a = load16(xr + j), b = load16(xr + j + q);
        store16(o + j, _mm512_fmadd_ps(b, _mm512_loadu_ps(s + j), _mm512_mul_ps(a, _mm512_loadu_ps(c + j))));
        store16(o + j + q, _mm512_fmadd_ps(a, _mm512_loadu_ps(s + j + q), _mm512_mul_ps(b, _mm512_loadu_ps(c + j + q))));
      }
  }
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#endif

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
// rasr's own products for AVX-512 (fp32 FMA; bf16 by VDPBF16PS). oneDNN's matmul ran attention's
// two products at about 70% of its 2048^3 peak: the scores have K = head_dim = 64, and the product
// with v has N = 64, where oneDNN leaves brgemm for gemm:jit. These kernels hold a tile of
// kRows query rows by up to 48 keys (or 32 channels) in registers, and run each group of kRows
// rows through scores, softmax and the product with v while the rows are still in L1.
// Each output is one chain of multiply-adds in a fixed order: the bits depend on the shapes alone.
constexpr int kRows = 8;        // query rows per step
constexpr std::int64_t kLanes = 16;  // fp32 lanes of a register: keys per panel, channels per column

std::int64_t panels_of(std::int64_t keys) { return (keys + kLanes - 1) / kLanes; }

// k (keys, hd) dense, as panels of 16 keys: panel p holds k[16p + l][e] at (p hd + e) 16 + l, so
// one load gives one channel of 16 keys; keys past the end are zero. fp32.
void pack_key_panels(const float* k, std::int64_t keys, std::int64_t hd, float* panels) {
  for (std::int64_t p = 0; p < panels_of(keys); ++p)
    for (std::int64_t l = 0; l < kLanes; ++l) {
      const std::int64_t key = p * kLanes + l;
      for (std::int64_t e = 0; e < hd; ++e) panels[(p * hd + e) * kLanes + l] = key < keys ? k[key * hd + e] : 0.0f;
    }
}
// bf16: channel pairs (2i, 2i+1) of 16 keys per 32-bit lane, the operand order of VDPBF16PS:
// panel p holds k[16p + l][2i + h] at ((p hd/2 + i) 16 + l) 2 + h. hd is even.
void pack_key_panels(const std::uint16_t* k, std::int64_t keys, std::int64_t hd, std::uint16_t* panels) {
  for (std::int64_t p = 0; p < panels_of(keys); ++p)
    for (std::int64_t l = 0; l < kLanes; ++l) {
      const std::int64_t key = p * kLanes + l;
      for (std::int64_t e = 0; e < hd; ++e)
        panels[((p * hd / 2 + e / 2) * kLanes + l) * 2 + e % 2] = key < keys ? k[key * hd + e] : std::uint16_t{0};
    }
}
// v (keys, hd), rows `stride` apart, as key pairs per 32-bit lane for the bf16 product with the
// weights: v[2i + h][e] at (i hd + e) 2 + h; a missing last key of an odd count is zero.
void pack_value_pairs(const std::uint16_t* v, std::int64_t stride, std::int64_t keys, std::int64_t hd,
                      std::uint16_t* pairs) {
  for (std::int64_t i = 0; i < (keys + 1) / 2; ++i)
    for (std::int64_t e = 0; e < hd; ++e)
      for (std::int64_t h = 0; h < 2; ++h) {
        const std::int64_t key = 2 * i + h;
        pairs[(i * hd + e) * 2 + h] = key < keys ? v[key * stride + e] : std::uint16_t{0};
      }
}

// One score tile's operands: R query rows (q rows hd apart) by C panels of keys.
template <class T>
struct ScoreTile {
  const T* q;
  std::int64_t hd;
  const T* panels;          // the tile's first panel
  std::int64_t panel_size;  // elements per panel (16 hd)
  float scale;
  float* scores;            // the tile's first score; rows `stride` apart
  std::int64_t stride;
  float* row_max;           // per row, 16 running lane maxima of the scores
  std::uint16_t last_valid; // lanes of the tile's last panel that are keys (not padding)
};

// Scales and stores a tile's scores, and folds them into the rows' running maxima: the softmax
// then needs one pass (exp and sum), not a second one for the maximum.
template <int R, int C, class T>
__attribute__((target("avx512f"))) inline void store_scores(__m512 (&acc)[R][C], const ScoreTile<T>& t) {
  const __m512 s = _mm512_set1_ps(t.scale);
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    __m512 top = _mm512_load_ps(t.row_max + r * kLanes);
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) {
      const __m512 v = _mm512_mul_ps(acc[r][c], s);
      _mm512_store_ps(t.scores + r * t.stride + c * kLanes, v);
      top = c == C - 1 ? _mm512_mask_max_ps(top, t.last_valid, top, v) : _mm512_max_ps(top, v);
    }
    _mm512_store_ps(t.row_max + r * kLanes, top);
  }
}

template <int R, int C>
__attribute__((target("avx512f"))) inline void zero_tile(__m512 (&acc)[R][C]) {
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) acc[r][c] = _mm512_setzero_ps();
}

// The register-blocked loop both products share: acc[r][c] = sum over `steps` s of
// a[r a_stride + s] (broadcast) times the 16 values at b + c b_block + s b_stride. fp32.
template <int R, int C>
__attribute__((target("avx512f"))) inline void accumulate_tile(__m512 (&acc)[R][C], const float* a,
                                                               std::int64_t a_stride, const float* b,
                                                               std::int64_t b_block, std::int64_t b_stride,
                                                               std::int64_t steps) {
  zero_tile(acc);
  for (std::int64_t s = 0; s < steps; ++s) {
    __m512 bv[C];
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) bv[c] = _mm512_loadu_ps(b + c * b_block + s * b_stride);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512 av = _mm512_set1_ps(a[r * a_stride + s]);
#pragma GCC unroll 4
      for (int c = 0; c < C; ++c) acc[r][c] = _mm512_fmadd_ps(av, bv[c], acc[r][c]);
    }
  }
}

// The same in bf16 by VDPBF16PS: step s takes the pair a[r a_stride + 2s, + 1] and the 16 lane
// pairs (32 values) at b + c b_block + s b_stride.
template <int R, int C>
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) inline void accumulate_tile(
    __m512 (&acc)[R][C], const std::uint16_t* a, std::int64_t a_stride, const std::uint16_t* b, std::int64_t b_block,
    std::int64_t b_stride, std::int64_t steps) {
  zero_tile(acc);
  for (std::int64_t s = 0; s < steps; ++s) {
    __m512bh bv[C];
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) bv[c] = reinterpret_cast<__m512bh>(_mm512_loadu_si512(b + c * b_block + s * b_stride));
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      std::uint32_t pair;
      std::memcpy(&pair, a + r * a_stride + 2 * s, sizeof pair);
      const __m512bh av = reinterpret_cast<__m512bh>(_mm512_set1_epi32(static_cast<int>(pair)));
#pragma GCC unroll 4
      for (int c = 0; c < C; ++c) acc[r][c] = _mm512_dpbf16_ps(acc[r][c], av, bv[c]);
    }
  }
}

// scores[r][16c + l] = scale * sum_e q[r][e] k[16c + l][e]: fp32 over the hd channels, bf16 over
// their hd/2 pairs.
template <int R, int C>
__attribute__((target("avx512f"))) void score_tile(const ScoreTile<float>& t) {
  __m512 acc[R][C];
  accumulate_tile(acc, t.q, t.hd, t.panels, t.panel_size, kLanes, t.hd);
  store_scores(acc, t);
}
template <int R, int C>
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) void score_tile(const ScoreTile<std::uint16_t>& t) {
  __m512 acc[R][C];
  accumulate_tile(acc, t.q, t.hd, t.panels, t.panel_size, 2 * kLanes, t.hd / 2);
  store_scores(acc, t);
}

// One product tile's operands: R rows of weights by 16 C channels of v.
template <class T>
struct MixTile {
  const T* weights;     // rows `stride` apart
  std::int64_t stride, keys;
  const T* v;           // fp32: rows v_stride apart; bf16: key pairs, pair rows v_stride apart
  std::int64_t v_stride;
  const float* inverse; // fp32: per row, 1 / the softmax's sum (bf16 weights are normalised)
  T* out;               // rows out_stride apart
  std::int64_t out_stride;
};

// out[r][16c + l] = inverse[r] * sum_j weights[r][j] v[j][16c + l] (fp32: the weights are the
// softmax's numerators, the division rides on the output).
template <int R, int C>
__attribute__((target("avx512f"))) void mix_tile(const MixTile<float>& t) {
  __m512 acc[R][C];
  accumulate_tile(acc, t.weights, t.stride, t.v, kLanes, t.v_stride, t.keys);
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    const __m512 f = _mm512_set1_ps(t.inverse[r]);
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) _mm512_storeu_ps(t.out + r * t.out_stride + c * kLanes, _mm512_mul_ps(acc[r][c], f));
  }
}

// bf16: normalised bf16 weights (rows completed by a zero to an even count) and key-pair v; the
// fp32 sums are rounded once to the bf16 output.
template <int R, int C>
__attribute__((target("avx512f,avx512bw,avx512vl,avx512bf16"))) void mix_tile(const MixTile<std::uint16_t>& t) {
  __m512 acc[R][C];
  accumulate_tile(acc, t.weights, t.stride, t.v, 2 * kLanes, t.v_stride, (t.keys + 1) / 2);
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
    for (int c = 0; c < C; ++c) store16(t.out + r * t.out_stride + c * kLanes, acc[r][c]);
}

// The tile for `rows` <= R rows: one instantiation per row count, for the last rows of a head.
template <int C, int R = kRows, class T>
void score_rows(int rows, const ScoreTile<T>& t) {
  if constexpr (R > 1)
    if (rows < R) return score_rows<C, R - 1>(rows, t);
  score_tile<R, C>(t);
}
template <int C, int R = kRows, class T>
void mix_rows(int rows, const MixTile<T>& t) {
  if constexpr (R > 1)
    if (rows < R) return mix_rows<C, R - 1>(rows, t);
  mix_tile<R, C>(t);
}

// row[j] = exp(row[j] - top) for the m scores of a row whose maximum is `top`; returns their sum
// (exp_row_avx512 without its maximum pass).
__attribute__((target("avx512f"))) float exp_shifted_avx512(float* row, std::int64_t m, float top) {
  const __m512 shift = _mm512_set1_ps(top);
  __m512 acc = _mm512_setzero_ps();
  std::int64_t j = 0;
  for (; j + 16 <= m; j += 16) {
    const __m512 e = ::rasr::detail::exp16(_mm512_sub_ps(_mm512_load_ps(row + j), shift));
    _mm512_store_ps(row + j, e);
    acc = _mm512_add_ps(acc, e);
  }
  if (j < m) {  // the same exp on the last lanes, masked
    const __mmask16 tail = static_cast<__mmask16>((1u << (m - j)) - 1u);
    const __m512 e = ::rasr::detail::exp16(_mm512_sub_ps(_mm512_maskz_loadu_ps(tail, row + j), shift));
    _mm512_mask_storeu_ps(row + j, tail, e);
    acc = _mm512_mask_add_ps(acc, tail, acc, e);
  }
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, acc);
  float sum = 0;
  for (int l = 0; l < 16; ++l) sum += lanes[l];
  return sum;
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#endif

// The softmax's scale on the scores, in both routes.
float score_scale(std::int64_t head_dim) {
  return static_cast<float>(1.0 / std::sqrt(static_cast<double>(head_dim)));
}

}  // namespace
}  // namespace rasr::backbone::attention

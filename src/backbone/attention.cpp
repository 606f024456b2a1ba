// Fused multi-head attention on oneDNN (attention.hpp).
#include "attention.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "item_threads.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/detail/avx2_exp.hpp"
#include "onednn_internal.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone::attention {
namespace {

using onednn::detail::cpu_engine;
using onednn::detail::guarded;
using onednn::detail::thread_stream;
using onednn::detail::user_scratchpad;
using dt = dnnl::memory::data_type;
using desc = dnnl::memory::desc;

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

bool has_avx512_bf16() {
  const CpuFeatures cpu = CpuFeatures::detect();
  return cpu.os_avx512 && cpu.avx512f && cpu.avx512bw && cpu.avx512vl && cpu.avx512_bf16;
}

using ExpRow = float (*)(float*, std::int64_t);
ExpRow exp_row_kernel() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  if (__builtin_cpu_supports("avx512f")) return exp_row_avx512;
  if (::rasr::detail::cpu_has_avx2_fma()) return exp_row_avx2;
#endif
  return exp_row_scalar;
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

// A primitive with its operands bound to memory objects whose handles move per call, and its
// own scratchpad.
struct Step {
  dnnl::primitive primitive;
  std::unordered_map<int, dnnl::memory> args;

  template <class Primitive, class PrimitiveDesc>
  void set(const PrimitiveDesc& pd, std::unordered_map<int, desc> operands) {
    primitive = Primitive(pd);
    args.clear();
    for (auto& [arg, d] : operands) args.emplace(arg, dnnl::memory(d, cpu_engine(), DNNL_MEMORY_NONE));
    args.emplace(DNNL_ARG_SCRATCHPAD, dnnl::memory(pd.scratchpad_desc(), cpu_engine()));
  }
  void bind(int arg, const void* data) { args.at(arg).set_data_handle(const_cast<void*>(data)); }
  void run() { primitive.execute(thread_stream(), args); }
};

// The two products for blocks of `rows` query rows (the softmax between them is rasr's).
struct BlockSteps {
  std::int64_t rows = 0;
  Step scores, mix;

  BlockSteps() = default;
  BlockSteps(std::int64_t rows_, const Shape& s, dt type) : rows(rows_) {
    const std::int64_t m = s.keys, hd = s.head_dim;
    const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(hd)));
    const desc q_block({rows, hd}, type, {hd, 1}), k_t({hd, m}, type, {1, hd}), logits({rows, m}, dt::f32, {m, 1}),
        weights({rows, m}, type, {m, 1}), values({m, hd}, type, {hd, 1}),
        out_block({rows, hd}, type, {s.heads * hd, 1});
    dnnl::primitive_attr scaled = user_scratchpad();
    scaled.set_output_scales(0, {scale});
    const dnnl::matmul::primitive_desc scores_pd(dnnl::matmul::desc(q_block, k_t, logits), scaled, cpu_engine());
    scores.set<dnnl::matmul>(
        scores_pd, {{DNNL_ARG_SRC, q_block}, {DNNL_ARG_WEIGHTS, k_t}, {DNNL_ARG_DST, logits}});
    const dnnl::matmul::primitive_desc mix_pd(dnnl::matmul::desc(weights, values, out_block), user_scratchpad(),
                                              cpu_engine());
    mix.set<dnnl::matmul>(
        mix_pd, {{DNNL_ARG_SRC, weights}, {DNNL_ARG_WEIGHTS, values}, {DNNL_ARG_DST, out_block}});
  }
};

// One thread's buffers and primitives for one call.
template <class T>
struct Workspace {
  std::vector<T> q, k, v;    // the head's rotated q and k, and its v, dense
  std::vector<float> logits; // one block's scaled scores
  std::vector<T> weights;    // its softmax, for bf16 (fp32 reuses logits, unnormalised)
  std::vector<float> inverse_sums;  // per row of the block
  BlockSteps full, tail;
};

template <class T>
void attend_typed(const Heads& q, const Heads& k, const Heads& v, const Shape& s, const Rotary& rope, T* out) {
  const dt type = std::is_same<T, float>::value ? dt::f32 : dt::bf16;
  const std::int64_t n = s.queries, m = s.keys, hd = s.head_dim;
  const std::int64_t block = std::min(query_block(m), n), tail_rows = n % block;
  static const ExpRow exp_row = exp_row_kernel();
  ::rasr::backbone::detail::for_each_item_alone(
      s.batch * s.heads,
      [&] {
        Workspace<T> w;
        w.q.resize(static_cast<std::size_t>(n * hd));
        w.k.resize(static_cast<std::size_t>(m * hd));
        w.v.resize(static_cast<std::size_t>(m * hd));
        w.logits.resize(static_cast<std::size_t>(block * m));
        if (!std::is_same<T, float>::value) w.weights.resize(static_cast<std::size_t>(block * m));
        w.inverse_sums.resize(static_cast<std::size_t>(block));
        guarded("attention primitives", [&] {
          w.full = BlockSteps(block, s, type);
          if (tail_rows) w.tail = BlockSteps(tail_rows, s, type);
        });
        return w;
      },
      [&](Workspace<T>& w, std::int64_t item) {
        const std::int64_t b = item / s.heads, h = item % s.heads;
        const T* qh = static_cast<const T*>(q.data) + b * q.batch_stride + h * q.head_stride;
        const T* kh = static_cast<const T*>(k.data) + b * k.batch_stride + h * k.head_stride;
        const T* vh = static_cast<const T*>(v.data) + b * v.batch_stride + h * v.head_stride;
        rotate(qh, q.token_stride, n, hd, rope, w.q.data());
        rotate(kh, k.token_stride, m, hd, rope, w.k.data());
        // A dense v lets oneDNN pick its brgemm kernel for the second product (not for strided v).
        rotate(vh, v.token_stride, m, hd, Rotary{}, w.v.data());
        void* weights = w.weights.empty() ? static_cast<void*>(w.logits.data()) : w.weights.data();
        guarded("attention", [&] {
          for (std::int64_t r0 = 0; r0 < n; r0 += block) {
            BlockSteps& steps = n - r0 >= block ? w.full : w.tail;
            steps.scores.bind(DNNL_ARG_SRC, w.q.data() + r0 * hd);
            steps.scores.bind(DNNL_ARG_WEIGHTS, w.k.data());
            steps.scores.bind(DNNL_ARG_DST, w.logits.data());
            steps.scores.run();
            thread_stream().wait();
            const std::int64_t rows = steps.rows;
            for (std::int64_t r = 0; r < rows; ++r) w.inverse_sums[r] = 1.0f / exp_row(w.logits.data() + r * m, m);
            if constexpr (!std::is_same<T, float>::value) {
              // bf16 weights are normalised before rounding, as the reference's softmax output is.
              static const bool bf16 = has_avx512_bf16();
              for (std::int64_t r = 0; r < rows; ++r) {
                const float* e = w.logits.data() + r * m;
                std::uint16_t* p = w.weights.data() + r * m;
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
                if (bf16) {
                  scale_to_bf16_avx512(e, w.inverse_sums[r], m, p);
                  continue;
                }
#endif
                for (std::int64_t j = 0; j < m; ++j) store(p + j, e[j] * w.inverse_sums[r]);
              }
            }
            T* out_block = out + (b * n + r0) * s.heads * hd + h * hd;
            steps.mix.bind(DNNL_ARG_SRC, weights);
            steps.mix.bind(DNNL_ARG_WEIGHTS, w.v.data());
            steps.mix.bind(DNNL_ARG_DST, out_block);
            steps.mix.run();
            thread_stream().wait();
            if constexpr (std::is_same<T, float>::value) {
              // fp32: the softmax's division, on the head_dim outputs instead of the keys' weights.
              for (std::int64_t r = 0; r < rows; ++r) {
                float* o = out_block + r * s.heads * hd;
                for (std::int64_t e = 0; e < hd; ++e) o[e] *= w.inverse_sums[r];
              }
            }
          }
        });
      });
}

}  // namespace

std::int64_t query_block(std::int64_t keys) {
  // A block's fp32 scores in about 768 KB (256 rows at the 768 keys of a 512x384 image), inside
  // a 1 MB L2 with the head's k and v; a multiple of 16 rows, 32 to 256. Measured on the AVX-512
  // EPYC at 768 keys: 64 rows 1.05 s, 128 rows 1.00 s, 256 rows 0.97 s of attention per pair.
  const std::int64_t rows = (192 * 1024) / std::max<std::int64_t>(keys, 1);
  return std::clamp<std::int64_t>(rows / 16 * 16, 32, 256);
}

void attend(const Heads& q, const Heads& k, const Heads& v, const Shape& s, const Rotary& rope, onednn::Type type,
            void* out) {
  if (s.batch <= 0 || s.heads <= 0 || s.queries <= 0 || s.keys <= 0 || s.head_dim <= 0)
    throw InvalidArgument(fmt::format("attention::attend: batch {}, heads {}, queries {}, keys {}, head_dim {}",
                                      s.batch, s.heads, s.queries, s.keys, s.head_dim));
  if (!q.data || !k.data || !v.data || !out) throw InvalidArgument("attention::attend: a null operand");
  if (rope.cos) {
    if (!rope.sin_signed || s.head_dim % 4)
      throw InvalidArgument(fmt::format("attention::attend: RoPE needs both tables and head_dim % 4 == 0 (head_dim {})",
                                        s.head_dim));
    if (rope.tokens < s.queries || rope.tokens < s.keys)
      throw InvalidArgument(fmt::format("attention::attend: RoPE tables for {} tokens, {} queries and {} keys",
                                        rope.tokens, s.queries, s.keys));
  }
  if (type == onednn::Type::f32)
    attend_typed(q, k, v, s, rope, static_cast<float*>(out));
  else
    attend_typed(q, k, v, s, rope, static_cast<std::uint16_t*>(out));
}

}  // namespace rasr::backbone::attention

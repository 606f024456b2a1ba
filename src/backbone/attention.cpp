// Fused multi-head attention (attention.hpp), the driver: per (image, head) on one thread, RoPE,
// then blocks of query rows through rasr's AVX-512 products (attention_kernels.hpp) or oneDNN's
// matmul (attention_onednn.hpp), as attention_dispatch.hpp chooses.
#include "attention.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "item_threads.hpp"
#include "rasr/backbone.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/detail/avx2_exp.hpp"
#include "onednn_internal.hpp"
#include "rasr/error.hpp"
#include "attention_kernels.hpp"
#include "attention_dispatch.hpp"
#include "attention_onednn.hpp"

namespace rasr::backbone::attention {
namespace {

// Zeroed 64-byte-aligned storage: the AVX-512 kernels load whole cache lines.
template <class T>
class Aligned {
 public:
  Aligned() = default;
  explicit Aligned(std::size_t n) : size_(n) {
    if (!n) return;
    const std::size_t bytes = (n * sizeof(T) + 63) / 64 * 64;
    data_.reset(static_cast<T*>(std::aligned_alloc(64, bytes)));
    if (!data_) throw std::bad_alloc();
    std::memset(data_.get(), 0, bytes);
  }
  T* data() const { return data_.get(); }
  bool empty() const { return size_ == 0; }

 private:
  struct Free {
    void operator()(T* p) const { std::free(p); }
  };
  std::unique_ptr<T, Free> data_;
  std::size_t size_ = 0;
};

// One thread's buffers (and, on the oneDNN route, primitives) for one call.
template <class T>
struct Workspace {
  Aligned<T> q, k, v;        // the head's rotated q and k, and its v, dense
  Aligned<float> logits;     // one block's scaled scores
  Aligned<T> weights;        // its softmax, for bf16 (fp32 reuses logits, unnormalised)
  Aligned<float> inverse_sums;  // per row of the block
  Aligned<T> key_panels, value_pairs;  // rasr's kernels: k as panels, bf16 v as key pairs
  Aligned<float> row_max;              // and the block's running score maxima
  BlockSteps full, tail;
};

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
// One (image, head) on rasr's kernels: q (n, hd) rotated and dense, k as panels, v rows
// `v_stride` apart (fp32: dense; bf16: packed key pairs); out rows `out_stride` apart.
// kRows query rows at a time: their scores (kRows x the keys rounded up to 16, in L1) with their
// maxima, the softmax in one pass, then the product with v.
template <class T>
void attend_head(const Workspace<T>& w, std::int64_t n, std::int64_t m, std::int64_t hd, const T* v,
                 std::int64_t v_stride, T* out, std::int64_t out_stride) {
  constexpr bool bf16 = !std::is_same<T, float>::value;
  const std::int64_t panel_count = panels_of(m), stride = panel_count * kLanes;
  const std::uint16_t last_valid = static_cast<std::uint16_t>((1u << (m - (panel_count - 1) * kLanes)) - 1u);
  ScoreTile<T> tile{nullptr, hd, nullptr, hd * kLanes,
                    score_scale(hd), nullptr, stride,
                    w.row_max.data(), 0xffff};
  float* scores = w.logits.data();
  float* inverse = w.inverse_sums.data();
  for (std::int64_t r0 = 0; r0 < n; r0 += kRows) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kRows, n - r0));
    tile.q = w.q.data() + r0 * hd;
    std::fill(w.row_max.data(), w.row_max.data() + kRows * kLanes, -INFINITY);
    for (std::int64_t p = 0; p < panel_count;) {
      const std::int64_t count = std::min<std::int64_t>(3, panel_count - p);
      tile.panels = w.key_panels.data() + p * tile.panel_size;
      tile.scores = scores + p * kLanes;
      tile.last_valid = p + count == panel_count ? last_valid : std::uint16_t{0xffff};
      if (count == 3) score_rows<3>(rows, tile);
      if (count == 2) score_rows<2>(rows, tile);
      if (count == 1) score_rows<1>(rows, tile);
      p += count;
    }
    for (int r = 0; r < rows; ++r) {
      const float* lanes = w.row_max.data() + r * kLanes;
      inverse[r] = 1.0f / exp_shifted_avx512(scores + r * stride, m, *std::max_element(lanes, lanes + kLanes));
    }
    MixTile<T> mix{nullptr, stride, m, v, v_stride, inverse, out + r0 * out_stride, out_stride};
    if constexpr (!bf16) {
      mix.weights = scores;
    } else {
      // Normalised before rounding, as the reference's softmax output is; an odd key count's
      // pair is completed by a zero weight.
      for (int r = 0; r < rows; ++r) {
        std::uint16_t* row = w.weights.data() + r * stride;
        scale_to_bf16_avx512(scores + r * stride, inverse[r], m, row);
        if (m % 2) row[m] = 0;
      }
      mix.weights = w.weights.data();
    }
    const std::int64_t pair = bf16 ? 2 : 1;  // v elements per channel
    for (std::int64_t c = 0; c < hd;) {
      const std::int64_t width = std::min<std::int64_t>(2 * kLanes, hd - c);
      mix.v = v + c * pair;
      mix.out = out + r0 * out_stride + c;
      if (width == 2 * kLanes) mix_rows<2>(rows, mix);
      else mix_rows<1>(rows, mix);
      c += width;
    }
  }
}
#endif

template <class T>
void attend_typed(const Heads& q, const Heads& k, const Heads& v, const Shape& s, const Rotary& rope, T* out,
                  bool rasr_products) {
  constexpr bool bf16 = !std::is_same<T, float>::value;
  const dt type = bf16 ? dt::bf16 : dt::f32;
  const std::int64_t n = s.queries, m = s.keys, hd = s.head_dim;
  const std::int64_t block = rasr_products ? kRows : std::min(query_block(m), n), tail_rows = n % block;
  const std::int64_t padded_keys = panels_of(m) * kLanes;
  static const ExpRow exp_row = exp_row_kernel().run;
  ::rasr::backbone::detail::for_each_item_alone(
      s.batch * s.heads,
      [&] {
        Workspace<T> w;
        w.q = Aligned<T>(static_cast<std::size_t>(n * hd));
        w.k = Aligned<T>(static_cast<std::size_t>(m * hd));
        if (!rasr_products || !bf16) w.v = Aligned<T>(static_cast<std::size_t>(m * hd));
        w.inverse_sums = Aligned<float>(static_cast<std::size_t>(block));
        if (rasr_products) {
          w.logits = Aligned<float>(static_cast<std::size_t>(block * padded_keys));
          if (bf16) {
            w.weights = Aligned<T>(static_cast<std::size_t>(block * padded_keys));
            w.value_pairs = Aligned<T>(static_cast<std::size_t>((m + 1) / 2 * 2 * hd));
          }
          w.key_panels = Aligned<T>(static_cast<std::size_t>(padded_keys * hd));
          w.row_max = Aligned<float>(static_cast<std::size_t>(kRows * kLanes));
          return w;
        }
        w.logits = Aligned<float>(static_cast<std::size_t>(block * m));
        if (bf16) w.weights = Aligned<T>(static_cast<std::size_t>(block * m));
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
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
        if (rasr_products) {
          pack_key_panels(w.k.data(), m, hd, w.key_panels.data());
          T* out_head = out + b * n * s.heads * hd + h * hd;
          if constexpr (bf16) {
            pack_value_pairs(vh, v.token_stride, m, hd, w.value_pairs.data());
            attend_head(w, n, m, hd, w.value_pairs.data(), 2 * hd, out_head, s.heads * hd);
          } else {
            // v copied dense: read in place, its rows lie a qkv row apart (12 KB in the encoder),
            // and the product's loads then miss the TLB (measured 7% slower per head).
            rotate(vh, v.token_stride, m, hd, Rotary{}, w.v.data());
            attend_head(w, n, m, hd, w.v.data(), hd, out_head, s.heads * hd);
          }
          return;
        }
#endif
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
            float* inverse_sums = w.inverse_sums.data();
            for (std::int64_t r = 0; r < rows; ++r) inverse_sums[r] = 1.0f / exp_row(w.logits.data() + r * m, m);
            if constexpr (bf16) {
              // bf16 weights are normalised before rounding, as the reference's softmax output is.
              static const bool has_bf16 = has_avx512_bf16();
              for (std::int64_t r = 0; r < rows; ++r) {
                const float* e = w.logits.data() + r * m;
                std::uint16_t* p = w.weights.data() + r * m;
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
                if (has_bf16) {
                  scale_to_bf16_avx512(e, inverse_sums[r], m, p);
                  continue;
                }
#endif
                for (std::int64_t j = 0; j < m; ++j) store(p + j, e[j] * inverse_sums[r]);
              }
            }
            T* out_block = out + (b * n + r0) * s.heads * hd + h * hd;
            steps.mix.bind(DNNL_ARG_SRC, weights);
            steps.mix.bind(DNNL_ARG_WEIGHTS, w.v.data());
            steps.mix.bind(DNNL_ARG_DST, out_block);
            steps.mix.run();
            thread_stream().wait();
            if constexpr (!bf16) {
              // fp32: the softmax's division, on the head_dim outputs instead of the keys' weights.
              for (std::int64_t r = 0; r < rows; ++r) {
                float* o = out_block + r * s.heads * hd;
                for (std::int64_t e = 0; e < hd; ++e) o[e] *= inverse_sums[r];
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

const char* products_kernel(onednn::Type type, std::int64_t head_dim) {
  if (!rasr_products_for(type, head_dim)) return "oneDNN matmul";
  return type == onednn::Type::bf16 ? "rasr avx512-bf16" : "rasr avx512";
}

void attend(const Heads& q, const Heads& k, const Heads& v, const Shape& s, const Rotary& rope, onednn::Type type,
            void* out, Products products) {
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
  const bool rasr_products = products == Products::fastest && rasr_products_for(type, s.head_dim);
  if (type == onednn::Type::f32)
    attend_typed(q, k, v, s, rope, static_cast<float*>(out), rasr_products);
  else
    attend_typed(q, k, v, s, rope, static_cast<std::uint16_t*>(out), rasr_products);
}

}  // namespace rasr::backbone::attention

namespace rasr::backbone {

std::string attention_kernel(const Mast3rConfig& c) {
  const auto type = c.precision == Precision::bf16 ? onednn::Type::bf16 : onednn::Type::f32;
  const std::string enc = attention::products_kernel(type, c.enc_num_heads ? c.enc_embed_dim / c.enc_num_heads : 0);
  const std::string dec = attention::products_kernel(type, c.dec_num_heads ? c.dec_embed_dim / c.dec_num_heads : 0);
  const std::string products = enc == dec ? enc : fmt::format("encoder {}, decoder {}", enc, dec);
  return fmt::format("{} products, {} softmax", products, attention::exp_row_kernel().name);
}

}  // namespace rasr::backbone

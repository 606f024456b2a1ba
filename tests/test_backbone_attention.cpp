// The fused multi-head attention kernel (src/backbone/attention.hpp) against attention computed
// here in double, with RoPE written the reference's way (x cos + rotate_half(x) sin per half):
// self-attention on the qkv projection's layout, cross-attention with separate q, k, v and other
// key counts, query counts that leave a tail block, heads of 8 and 64 channels; and the bits'
// independence from the thread count and from the batch an image is in.
#include <catch2/catch.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "../src/backbone/attention.hpp"  // white-box: internal to rasr::backbone
#include "rasr/backbone.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/detail/avx2_exp.hpp"
#include "rasr/error.hpp"

namespace {

namespace attention = rasr::backbone::attention;
using rasr::backbone::onednn::Type;

// RoPE tables for `tokens` positions: angles t * f_j, the same frequencies in both halves'
// quarters, as RoPE2D lays them out (cos and the plain sin; the kernel takes sin signed).
struct Tables {
  std::vector<float> cos, sin, sin_signed;
  std::int64_t tokens = 0;
  attention::Rotary rotary() const { return {cos.data(), sin_signed.data(), tokens}; }
};

Tables make_tables(std::int64_t tokens, std::int64_t hd) {
  Tables t;
  t.tokens = tokens;
  const std::int64_t q = hd / 4;
  for (std::int64_t i = 0; i < tokens; ++i)
    for (std::int64_t j = 0; j < hd; ++j) {
      // Rows and columns of a 7-wide grid drive the two halves, as RoPE2D's y and x do.
      const double pos = j < hd / 2 ? static_cast<double>(i / 7) : static_cast<double>(i % 7);
      const double angle = pos * std::pow(100.0, -static_cast<double>(j % q) / static_cast<double>(q));
      t.cos.push_back(static_cast<float>(std::cos(angle)));
      t.sin.push_back(static_cast<float>(std::sin(angle)));
      t.sin_signed.push_back((j % (2 * q)) < q ? -t.sin.back() : t.sin.back());
    }
  return t;
}

struct Case {
  std::int64_t batch, heads, queries, keys, hd;
};

// Per image: q (queries, heads, hd), k and v (keys, heads, hd), row-major; values of order 1
// with a spread that gives peaked and flat softmax rows alike.
struct Data {
  std::vector<float> q, k, v;
};

Data make_data(const Case& c, std::uint32_t seed, float logit_scale = 2.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  Data d;
  d.q.resize(static_cast<std::size_t>(c.batch * c.queries * c.heads * c.hd));
  d.k.resize(static_cast<std::size_t>(c.batch * c.keys * c.heads * c.hd));
  d.v.resize(d.k.size());
  for (float& x : d.q) x = unit(rng) * logit_scale;
  for (float& x : d.k) x = unit(rng) * logit_scale;
  for (float& x : d.v) x = unit(rng);
  return d;
}

attention::Heads view(const std::vector<float>& x, const Case& c, std::int64_t tokens) {
  return {x.data(), tokens * c.heads * c.hd, c.heads * c.hd, c.hd};
}

// rotate_half form: per half [a, b] -> [a cos - b sin, b cos + a sin] on its two quarters.
std::vector<double> rotated(const float* x, std::int64_t t, std::int64_t hd, const Tables* rope) {
  std::vector<double> out(x, x + hd);
  if (!rope) return out;
  const std::int64_t q = hd / 4;
  for (std::int64_t half = 0; half < hd; half += 2 * q)
    for (std::int64_t j = 0; j < q; ++j) {
      const std::int64_t a = half + j, b = half + q + j;
      const double ca = rope->cos[t * hd + a], sa = rope->sin[t * hd + a];
      const double cb = rope->cos[t * hd + b], sb = rope->sin[t * hd + b];
      out[a] = x[a] * ca - static_cast<double>(x[b]) * sa;
      out[b] = x[b] * cb + static_cast<double>(x[a]) * sb;
    }
  return out;
}

std::vector<double> reference(const Case& c, const Data& d, const Tables* rope) {
  std::vector<double> out(static_cast<std::size_t>(c.batch * c.queries * c.heads * c.hd));
  const double scale = 1.0 / std::sqrt(static_cast<double>(c.hd));
  for (std::int64_t b = 0; b < c.batch; ++b)
    for (std::int64_t h = 0; h < c.heads; ++h) {
      std::vector<std::vector<double>> keys;
      for (std::int64_t j = 0; j < c.keys; ++j)
        keys.push_back(rotated(&d.k[((b * c.keys + j) * c.heads + h) * c.hd], j, c.hd, rope));
      for (std::int64_t i = 0; i < c.queries; ++i) {
        const auto qi = rotated(&d.q[((b * c.queries + i) * c.heads + h) * c.hd], i, c.hd, rope);
        std::vector<double> logits(static_cast<std::size_t>(c.keys));
        for (std::int64_t j = 0; j < c.keys; ++j) {
          double s = 0;
          for (std::int64_t e = 0; e < c.hd; ++e) s += qi[e] * keys[j][e];
          logits[j] = s * scale;
        }
        const double top = *std::max_element(logits.begin(), logits.end());
        double sum = 0;
        for (double& l : logits) sum += (l = std::exp(l - top));
        double* o = &out[((b * c.queries + i) * c.heads + h) * c.hd];
        for (std::int64_t j = 0; j < c.keys; ++j)
          for (std::int64_t e = 0; e < c.hd; ++e) o[e] += logits[j] / sum * d.v[((b * c.keys + j) * c.heads + h) * c.hd + e];
      }
    }
  return out;
}

std::vector<float> fused(const Case& c, const Data& d, const Tables* rope,
                         attention::Products products = attention::Products::fastest) {
  std::vector<float> out(static_cast<std::size_t>(c.batch * c.queries * c.heads * c.hd), NAN);
  attention::attend(view(d.q, c, c.queries), view(d.k, c, c.keys), view(d.v, c, c.keys),
                    {c.batch, c.heads, c.queries, c.keys, c.hd}, rope ? rope->rotary() : attention::Rotary{},
                    Type::f32, out.data(), products);
  return out;
}

// Both routes: rasr's AVX-512 products (where the CPU has them and head_dim % 16 == 0) and oneDNN's.
constexpr attention::Products kRoutes[] = {attention::Products::fastest, attention::Products::onednn};

bool has_avx512() {
  const rasr::CpuFeatures cpu = rasr::CpuFeatures::detect();
  return cpu.os_avx512 && cpu.avx512f;
}

double max_error(const std::vector<float>& got, const std::vector<double>& want) {
  REQUIRE(got.size() == want.size());
  double worst = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    if (!std::isfinite(got[i])) return INFINITY;
    worst = std::max(worst, std::abs(got[i] - want[i]));
  }
  return worst;
}

}  // namespace

TEST_CASE("attention: fused kernel matches double-precision attention with RoPE") {
  const Case cases[] = {
      {1, 1, 5, 5, 8},       // fewer queries than one block
      {2, 3, 77, 77, 8},     // self-attention, batch, several heads
      {1, 2, 300, 300, 64},  // several blocks and a tail at the released head size
      {2, 2, 40, 130, 64},   // cross-attention: more keys than queries
      {1, 4, 130, 20, 16},   // fewer keys than queries
      {1, 2, 77, 77, 16},    // an odd key count: a part-filled last key panel, 5 rows after the 8-row steps
      {1, 1, 9, 33, 64},     // one key past two whole panels
      {1, 2, 20, 300, 48},   // channels in one 32-wide and one 16-wide step
  };
  for (const auto products : kRoutes)
    for (const Case& c : cases) {
      CAPTURE(products == attention::Products::fastest, c.batch, c.heads, c.queries, c.keys, c.hd,
              attention::query_block(c.keys));
      const Data d = make_data(c, 11u + static_cast<std::uint32_t>(c.queries));
      const Tables rope = make_tables(std::max(c.queries, c.keys) + 3, c.hd);
      // Outputs are convex mixes of v (|v| <= 1): an absolute bound is a relative one.
      CHECK(max_error(fused(c, d, &rope, products), reference(c, d, &rope)) < 2e-6);
      CHECK(max_error(fused(c, d, nullptr, products), reference(c, d, nullptr)) < 2e-6);
    }
}

TEST_CASE("attention: the kernels each route runs") {
  const char* fast = attention::products_kernel(Type::f32, 64);
  CHECK(std::string(fast) == (has_avx512() ? "rasr avx512" : "oneDNN matmul"));
  CHECK(std::string(attention::products_kernel(Type::f32, 8)) == "oneDNN matmul");  // not whole registers
  CHECK(std::string(attention::products_kernel(Type::bf16, 64)) ==
        (rasr::CpuFeatures::detect().bf16() && rasr::CpuFeatures::detect().avx512_bf16 ? "rasr avx512-bf16"
                                                                                         : "oneDNN matmul"));
}

TEST_CASE("attention: the report names the products' and the softmax's kernels per stack") {
  rasr::backbone::Mast3rConfig c = rasr::backbone::Mast3rConfig::released();  // head_dim 64 in both stacks
  const std::string softmax = has_avx512() ? "avx512" : rasr::detail::cpu_has_avx2_fma() ? "avx2" : "portable";
  CHECK(rasr::backbone::attention_kernel(c) ==
        std::string(attention::products_kernel(Type::f32, 64)) + " products, " + softmax + " softmax");
  c.precision = rasr::backbone::Precision::bf16;
  CHECK(rasr::backbone::attention_kernel(c) ==
        std::string(attention::products_kernel(Type::bf16, 64)) + " products, " + softmax + " softmax");
  // A decoder of head_dim 8 runs oneDNN's products wherever the encoder runs rasr's.
  c.precision = rasr::backbone::Precision::fp32;
  c.dec_embed_dim = 96;
  const std::string encoder = attention::products_kernel(Type::f32, 64);
  CHECK(rasr::backbone::attention_kernel(c) ==
        (encoder == "oneDNN matmul" ? encoder : "encoder " + encoder + ", decoder oneDNN matmul") + " products, " +
            softmax + " softmax");
}

TEST_CASE("attention: rows whose scores all lie far below zero (padding keys must not set the maximum)") {
  // Scores near -128 everywhere: a maximum taken over the zero scores of a panel's padding lanes
  // would clamp every exp to the same value and give uniform weights instead of the softmax.
  const Case c{1, 2, 19, 20, 64};
  Data d = make_data(c, 21, 0.3f);
  for (float& x : d.q) x -= 4.0f;
  for (float& x : d.k) x += 4.0f;
  for (const auto products : kRoutes) {
    CAPTURE(products == attention::Products::fastest);
    // Scores of magnitude ~128 carry float rounding of ~1e-5 into the weights; uniform weights
    // would be off by ~0.1.
    CHECK(max_error(fused(c, d, nullptr, products), reference(c, d, nullptr)) < 3e-5);
  }
}

TEST_CASE("attention: the qkv projection's layout (q, k, v side by side per token)") {
  const Case c{2, 3, 70, 70, 16};
  const Data d = make_data(c, 5);
  const std::int64_t width = c.heads * c.hd, row = 3 * width;
  std::vector<float> qkv(static_cast<std::size_t>(c.batch * c.queries * row));
  for (std::int64_t t = 0; t < c.batch * c.queries; ++t) {
    std::memcpy(&qkv[t * row], &d.q[t * width], sizeof(float) * width);
    std::memcpy(&qkv[t * row + width], &d.k[t * width], sizeof(float) * width);
    std::memcpy(&qkv[t * row + 2 * width], &d.v[t * width], sizeof(float) * width);
  }
  const Tables rope = make_tables(c.queries, c.hd);
  std::vector<float> out(static_cast<std::size_t>(c.batch * c.queries * width));
  const std::int64_t image = c.queries * row;
  attention::attend({qkv.data(), image, row, c.hd}, {qkv.data() + width, image, row, c.hd},
                    {qkv.data() + 2 * width, image, row, c.hd}, {c.batch, c.heads, c.queries, c.queries, c.hd},
                    rope.rotary(), Type::f32, out.data());
  CHECK(out == fused(c, d, &rope));  // the strides change where operands are read, not the bits
  CHECK(max_error(out, reference(c, d, &rope)) < 2e-6);
}

TEST_CASE("attention: bits do not depend on the thread count or the batch") {
  const Case c{3, 4, 200, 200, 64};
  const Data d = make_data(c, 7);
  const Tables rope = make_tables(c.queries, c.hd);
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
  const std::vector<float> one = fused(c, d, &rope);
  omp_set_num_threads(2);
  const std::vector<float> two = fused(c, d, &rope);
  omp_set_num_threads(saved);
  CHECK(one == two);
  // The second image alone.
  const Case single{1, c.heads, c.queries, c.keys, c.hd};
  const std::size_t per_image = static_cast<std::size_t>(c.queries * c.heads * c.hd);
  Data alone;
  alone.q.assign(d.q.begin() + per_image, d.q.begin() + 2 * per_image);
  alone.k.assign(d.k.begin() + per_image, d.k.begin() + 2 * per_image);
  alone.v.assign(d.v.begin() + per_image, d.v.begin() + 2 * per_image);
  const std::vector<float> by_itself = fused(single, alone, &rope);
  CHECK(std::equal(by_itself.begin(), by_itself.end(), two.begin() + per_image));
}

TEST_CASE("attention: bf16 operands where the CPU has bf16, within bf16 rounding") {
  if (!rasr::CpuFeatures::detect().bf16()) {
    WARN("no AVX512-BF16/AMX-BF16 on this CPU: the bf16 kernel is not run here");
    CHECK_FALSE(rasr::CpuFeatures::detect().bf16());
    return;
  }
  // head_dim 64 takes the AVX-512 RoPE, 16 the portable one.
  for (const Case& c : {Case{1, 2, 100, 100, 64}, Case{1, 3, 50, 70, 16}, Case{1, 2, 31, 45, 32}}) {
    CAPTURE(c.hd, c.keys);
    const Data d = make_data(c, 9);
    const Tables rope = make_tables(std::max(c.queries, c.keys), c.hd);
    auto to_bf16 = [](const std::vector<float>& x) {
      std::vector<std::uint16_t> out(x.size());
      for (std::size_t i = 0; i < x.size(); ++i) {
        std::uint32_t bits;
        std::memcpy(&bits, &x[i], 4);
        out[i] = static_cast<std::uint16_t>((bits + 0x7fffu + ((bits >> 16) & 1u)) >> 16);
      }
      return out;
    };
    const auto q = to_bf16(d.q), k = to_bf16(d.k), v = to_bf16(d.v);
    const std::int64_t width = c.heads * c.hd;
    for (const auto products : kRoutes) {
      CAPTURE(products == attention::Products::fastest);
      std::vector<std::uint16_t> out(static_cast<std::size_t>(c.queries * width));
      attention::attend({q.data(), c.queries * width, width, c.hd}, {k.data(), c.keys * width, width, c.hd},
                        {v.data(), c.keys * width, width, c.hd}, {1, c.heads, c.queries, c.keys, c.hd},
                        rope.rotary(), Type::bf16, out.data(), products);
      std::vector<float> widened(out.size());
      for (std::size_t i = 0; i < out.size(); ++i) {
        const std::uint32_t bits = static_cast<std::uint32_t>(out[i]) << 16;
        std::memcpy(&widened[i], &bits, 4);
      }
      CHECK(max_error(widened, reference(c, d, &rope)) < 0.02);
    }
  }
}

TEST_CASE("attention: bad shapes and RoPE tables are refused by name") {
  const Case c{1, 1, 4, 4, 8};
  const Data d = make_data(c, 3);
  std::vector<float> out(32);
  const Tables short_rope = make_tables(3, c.hd);
  CHECK_THROWS_WITH(attention::attend(view(d.q, c, 4), view(d.k, c, 4), view(d.v, c, 4), {1, 1, 4, 4, 8},
                                      short_rope.rotary(), Type::f32, out.data()),
                    Catch::Contains("RoPE tables for 3 tokens"));
  CHECK_THROWS_AS(attention::attend(view(d.q, c, 4), view(d.k, c, 4), view(d.v, c, 4), {1, 1, 0, 4, 8},
                                    attention::Rotary{}, Type::f32, out.data()),
                  rasr::InvalidArgument);
  const Tables odd = make_tables(4, 6);
  CHECK_THROWS_WITH(attention::attend(view(d.q, c, 4), view(d.k, c, 4), view(d.v, c, 4), {1, 1, 4, 4, 6},
                                      odd.rotary(), Type::f32, out.data()),
                    Catch::Contains("head_dim % 4"));
}

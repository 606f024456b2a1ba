// 2x bilinear upsampling by bands of rows (upsample.hpp).
#include "upsample.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "rasr/detail/exact.hpp"

namespace rasr::backbone::upsample {
namespace {

struct Source {
  std::int64_t i0 = 0, i1 = 0;
  float l0 = 1.0f, l1 = 0.0f;
};

RASR_EXACT_BEGIN
// LibTorch's align_corners source index: the scale (in - 1) / (out - 1) in float, the source
// position scale * index in double, the lower neighbour clamped to the map and its weight
// clamped to [0, 1], then rounded to float.
Source source(std::int64_t index, std::int64_t in_size, std::int64_t out_size) {
  if (in_size == out_size) return {index, index, 1.0f, 0.0f};
  const float scale = out_size > 1 ? static_cast<float>(in_size - 1) / static_cast<float>(out_size - 1) : 0.0f;
  const double real = static_cast<double>(scale) * static_cast<double>(index);
  Source s;
  s.i0 = std::min(static_cast<std::int64_t>(real), in_size - 1);
  s.i1 = s.i0 + (s.i0 < in_size - 1 ? 1 : 0);
  s.l1 = static_cast<float>(std::min(std::max(real - static_cast<double>(s.i0), 0.0), 1.0));
  s.l0 = 1.0f - s.l1;
  return s;
}

// One output pixel's channels: a w00 + (b w01 + (d w11 + c w10)), each + fused with its
// product (one rounding), as LibTorch's vectorised loop compiles.
inline void pixel(const float* a, const float* b, const float* c, const float* d, float w00, float w01, float w10,
                  float w11, std::int64_t from, std::int64_t channels, float* out) {
  for (std::int64_t k = from; k < channels; ++k)
    out[k] = std::fma(a[k], w00, std::fma(b[k], w01, std::fma(d[k], w11, c[k] * w10)));
}

struct Weights {
  float w00, w01, w10, w11;
};
inline Weights weights(const Source& h, const Source& w) {
  return {h.l0 * w.l0, h.l0 * w.l1, h.l1 * w.l0, h.l1 * w.l1};
}

void row_plain(const float* x, std::int64_t width, std::int64_t channels, const Source& h,
               const std::vector<Source>& ws, float* y) {
  const float* r0 = x + h.i0 * width * channels;
  const float* r1 = x + h.i1 * width * channels;
  for (std::size_t ow = 0; ow < ws.size(); ++ow) {
    const Source& w = ws[ow];
    const Weights k = weights(h, w);
    pixel(r0 + w.i0 * channels, r0 + w.i1 * channels, r1 + w.i0 * channels, r1 + w.i1 * channels, k.w00, k.w01,
          k.w10, k.w11, 0, channels, y + static_cast<std::int64_t>(ow) * channels);
  }
}

#if defined(__x86_64__)
// The same with 8 channels per FMA instruction (the fused operations round as std::fma does).
__attribute__((target("avx2,fma"))) void row_fma(const float* x, std::int64_t width, std::int64_t channels,
                                                 const Source& h, const std::vector<Source>& ws, float* y) {
  const float* r0 = x + h.i0 * width * channels;
  const float* r1 = x + h.i1 * width * channels;
  for (std::size_t ow = 0; ow < ws.size(); ++ow) {
    const Source& w = ws[ow];
    const Weights k = weights(h, w);
    const float *a = r0 + w.i0 * channels, *b = r0 + w.i1 * channels, *c = r1 + w.i0 * channels,
                *d = r1 + w.i1 * channels;
    float* out = y + static_cast<std::int64_t>(ow) * channels;
    const __m256 w00 = _mm256_set1_ps(k.w00), w01 = _mm256_set1_ps(k.w01), w10 = _mm256_set1_ps(k.w10),
                 w11 = _mm256_set1_ps(k.w11);
    std::int64_t i = 0;
    for (; i + 8 <= channels; i += 8) {
      const __m256 cd = _mm256_fmadd_ps(_mm256_loadu_ps(d + i), w11, _mm256_mul_ps(_mm256_loadu_ps(c + i), w10));
      const __m256 bcd = _mm256_fmadd_ps(_mm256_loadu_ps(b + i), w01, cd);
      _mm256_storeu_ps(out + i, _mm256_fmadd_ps(_mm256_loadu_ps(a + i), w00, bcd));
    }
    pixel(a, b, c, d, k.w00, k.w01, k.w10, k.w11, i, channels, out);
  }
}
#endif
RASR_EXACT_END

}  // namespace

void bilinear2x_rows(const float* x, std::int64_t height, std::int64_t width, std::int64_t channels,
                     std::int64_t first, std::int64_t rows, float* y) {
  const std::int64_t out_height = 2 * height, out_width = 2 * width;
  std::vector<Source> ws(static_cast<std::size_t>(out_width));
  for (std::int64_t ow = 0; ow < out_width; ++ow) ws[static_cast<std::size_t>(ow)] = source(ow, width, out_width);
  auto row = row_plain;
#if defined(__x86_64__)
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) row = row_fma;
#endif
#pragma omp parallel for schedule(static)
  for (std::int64_t r = 0; r < rows; ++r)
    row(x, width, channels, source(first + r, height, out_height), ws, y + r * out_width * channels);
}

}  // namespace rasr::backbone::upsample

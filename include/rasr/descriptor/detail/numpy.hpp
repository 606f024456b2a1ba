#pragma once
// NumPy-compatible reductions on float32 series, for the descriptor (part of rasr/descriptor.hpp):
// pairwise sums in NumPy's order and buffer sizes, np.mean and np.std, the 'linear' percentile's
// position and blend, and the per-pixel L2 norm. Each reproduces NumPy 1.24 bit for bit.
#include <cmath>
#include <cstddef>

#include "rasr/detail/exact.hpp"

RASR_EXACT_BEGIN

namespace rasr::descriptor::detail {

// np.add.reduce over a contiguous float32 vector: pairwise summation with 8 partial sums in
// blocks of up to 128 (numpy/core/src/umath/loops_utils.h). `f` maps each element first, so the
// variance pass can sum squared deviations without storing them.
template <class F>
float pairwise_sum(const float* a, std::size_t n, const F& f) {
  if (n < 8) {
    float res = 0.0f;
    for (std::size_t i = 0; i < n; ++i) res += f(a[i]);
    return res;
  }
  if (n <= 128) {
    float r[8];
    for (int j = 0; j < 8; ++j) r[j] = f(a[j]);
    std::size_t i = 8;
    const std::size_t whole = n - n % 8;
    for (; i < whole; i += 8)
      for (int j = 0; j < 8; ++j) r[j] += f(a[i + j]);
    float res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += f(a[i]);
    return res;
  }
  std::size_t n2 = n / 2;
  n2 -= n2 % 8;
  return pairwise_sum(a, n2, f) + pairwise_sum(a + n2, n - n2, f);
}

inline float pairwise_sum(const float* a, std::size_t n) {
  return pairwise_sum(a, n, [](float x) { return x; });
}

// np.add.reduce as the ufunc machinery runs it on a long vector: the inner loop sees buffers of
// NPY_BUFSIZE (8192) elements, each summed pairwise, accumulated in order into the float32 output.
template <class F>
float numpy_sum(const float* a, std::size_t n, const F& f) {
  constexpr std::size_t kBuffer = 8192;
  float total = 0.0f;
  for (std::size_t i = 0; i < n; i += kBuffer) total += pairwise_sum(a + i, std::min(kBuffer, n - i), f);
  return total;
}

// np.mean of a float32 vector (float32 sum, divided as NumPy does, rounded to float32).
inline float numpy_mean(const float* a, std::size_t n) {
  const float sum = numpy_sum(a, n, [](float x) { return x; });
  return static_cast<float>(static_cast<double>(sum) / static_cast<double>(n));
}

// np.std (ddof 0) of a float32 vector, given its np.mean.
inline float numpy_std(const float* a, std::size_t n, float mean) {
  const float ss = numpy_sum(a, n, [mean](float x) {
    const float d = x - mean;
    return d * d;
  });
  return std::sqrt(static_cast<float>(static_cast<double>(ss) / static_cast<double>(n)));
}

// Where NumPy's 'linear' percentile q (0..100) of n sorted values falls: the lower order
// statistic `lo`, the upper one `lo + 1` (or lo itself at the top) and the blend weight.
struct PercentilePosition {
  std::size_t lo = 0, hi = 0;
  double t = 0.0;
};

inline PercentilePosition percentile_position(std::size_t n, double q) {
  const double virtual_index = static_cast<double>(n - 1) * (q / 100.0);
  PercentilePosition p;
  const double lo = std::floor(virtual_index);
  p.t = virtual_index - lo;
  if (virtual_index >= static_cast<double>(n - 1)) {
    p.lo = p.hi = n - 1;
  } else {
    p.lo = static_cast<std::size_t>(lo);
    p.hi = p.lo + 1;
  }
  return p;
}

// NumPy's _lerp(a, b, t) on float32 order statistics: the difference is a float32 subtraction,
// the blend float64, taken from the nearer end for accuracy.
inline double numpy_lerp(float a, float b, double t) {
  const float diff = b - a;
  if (t >= 0.5) return static_cast<double>(b) - static_cast<double>(diff) * (1.0 - t);
  return static_cast<double>(a) + static_cast<double>(diff) * t;
}

// np.linalg.norm(x, axis=-1) of one float32 pixel: squares summed as NumPy's reduction does
// (sequentially below 8 channels, else pairwise with 8 partial sums).
inline float l2_norm(const float* x, std::size_t channels) {
  if (channels == 3) return std::sqrt((x[0] * x[0] + x[1] * x[1]) + x[2] * x[2]);
  if (channels == 24) {
    float r[8];
    for (int j = 0; j < 8; ++j) r[j] = x[j] * x[j];
    for (int j = 0; j < 8; ++j) r[j] += x[8 + j] * x[8 + j];
    for (int j = 0; j < 8; ++j) r[j] += x[16 + j] * x[16 + j];
    return std::sqrt(((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7])));
  }
  return std::sqrt(pairwise_sum(x, channels, [](float a) { return a * a; }));
}

}  // namespace rasr::descriptor::detail

RASR_EXACT_END

// A Pillow-compatible resampler for 8-bit RGB (the algorithm of Pillow's libImaging/Resample.c,
// re-implemented): for every output pixel the filter, stretched by the downscale factor, is
// sampled at the input pixel centres inside its support, normalised to sum 1, and converted to
// fixed point with 22 fraction bits; sums start at one half and are clipped to 0..255. The
// horizontal pass runs first (only over the rows the vertical pass reads), its 8-bit result feeds
// the vertical pass.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/image/preprocess.hpp"

namespace rasr::image {
namespace {

constexpr int kPrecisionBits = 32 - 8 - 2;
constexpr double kPi = 3.14159265358979323846;

double sinc(double x) {
  if (x == 0.0) return 1.0;
  x *= kPi;
  return std::sin(x) / x;
}

double lanczos(double x) { return (-3.0 <= x && x < 3.0) ? sinc(x) * sinc(x / 3.0) : 0.0; }

double bicubic(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

// Fixed-point taps for one axis: output pixel i reads inputs first[i] .. first[i] + count[i] - 1
// with weights taps[i * width ..].
struct Taps {
  int width = 0;  // taps per output pixel (the maximum support)
  std::vector<int> first, count;
  std::vector<std::int32_t> weights;
};

Taps make_taps(int in_size, int out_size, Filter filter) {
  const double filter_support = filter == Filter::lanczos ? 3.0 : 2.0;
  double (*kernel)(double) = filter == Filter::lanczos ? lanczos : bicubic;
  const double scale = static_cast<double>(in_size) / out_size;
  const double filter_scale = std::max(scale, 1.0);  // widen the kernel only when shrinking
  const double support = filter_support * filter_scale;
  Taps t;
  t.width = static_cast<int>(std::ceil(support)) * 2 + 1;
  t.first.resize(out_size);
  t.count.resize(out_size);
  t.weights.assign(static_cast<std::size_t>(out_size) * t.width, 0);
  std::vector<double> w(t.width);
  for (int i = 0; i < out_size; ++i) {
    const double center = (i + 0.5) * scale;
    const double inv = 1.0 / filter_scale;
    // Truncation toward zero of centre -/+ support + 0.5, as Pillow rounds the bounds.
    int lo = static_cast<int>(center - support + 0.5);
    if (lo < 0) lo = 0;
    int hi = static_cast<int>(center + support + 0.5);
    if (hi > in_size) hi = in_size;
    const int n = hi - lo;
    double total = 0.0;
    for (int k = 0; k < n; ++k) {
      w[k] = kernel((k + lo - center + 0.5) * inv);
      total += w[k];
    }
    for (int k = 0; k < n; ++k) {
      const double v = total != 0.0 ? w[k] / total : w[k];
      const double scaled = v * (1 << kPrecisionBits);
      t.weights[static_cast<std::size_t>(i) * t.width + k] =
          static_cast<std::int32_t>(v < 0 ? -0.5 + scaled : 0.5 + scaled);
    }
    t.first[i] = lo;
    t.count[i] = n;
  }
  return t;
}

inline std::uint8_t clip8(std::int32_t v) {
  if (v >= (1 << kPrecisionBits << 8)) return 255;
  if (v <= 0) return 0;
  return static_cast<std::uint8_t>(v >> kPrecisionBits);
}

// Rows [row0, row0 + out.height) of `in`, resampled horizontally into `out`.
void horizontal(const RgbImage& in, int row0, const Taps& t, RgbImage& out) {
  for (int y = 0; y < out.height; ++y) {
    const std::uint8_t* src = in.row(row0 + y);
    std::uint8_t* dst = out.row(y);
    for (int x = 0; x < out.width; ++x) {
      const std::int32_t* k = &t.weights[static_cast<std::size_t>(x) * t.width];
      const std::uint8_t* s = src + t.first[x] * 3;
      std::int32_t r = 1 << (kPrecisionBits - 1), g = r, b = r;
      for (int j = 0; j < t.count[x]; ++j) {
        r += s[3 * j] * k[j];
        g += s[3 * j + 1] * k[j];
        b += s[3 * j + 2] * k[j];
      }
      dst[3 * x] = clip8(r);
      dst[3 * x + 1] = clip8(g);
      dst[3 * x + 2] = clip8(b);
    }
  }
}

// `in` resampled vertically into `out`; taps index rows of `in` shifted by -row0.
void vertical(const RgbImage& in, int row0, const Taps& t, RgbImage& out) {
  const std::size_t stride = static_cast<std::size_t>(in.width) * 3;
  std::vector<std::int32_t> acc(stride);
  for (int y = 0; y < out.height; ++y) {
    const std::int32_t* k = &t.weights[static_cast<std::size_t>(y) * t.width];
    std::fill(acc.begin(), acc.end(), 1 << (kPrecisionBits - 1));
    for (int j = 0; j < t.count[y]; ++j) {
      const std::uint8_t* src = in.row(t.first[y] - row0 + j);
      const std::int32_t w = k[j];
      for (std::size_t i = 0; i < stride; ++i) acc[i] += src[i] * w;
    }
    std::uint8_t* dst = out.row(y);
    for (std::size_t i = 0; i < stride; ++i) dst[i] = clip8(acc[i]);
  }
}

}  // namespace

RgbImage resize(const RgbImage& image, int width, int height, Filter filter) try {
  if (width <= 0 || height <= 0)
    throw InvalidArgument("image::resize: target size " + std::to_string(width) + "x" +
                          std::to_string(height) + " is not positive");
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw InvalidArgument("image::resize: empty or inconsistent source image");
  if (width == image.width && height == image.height) return image;

  const bool need_horizontal = width != image.width;
  const bool need_vertical = height != image.height;
  const Taps vt = make_taps(image.height, height, filter);
  if (!need_horizontal) {
    RgbImage out(width, height);
    vertical(image, 0, vt, out);
    return out;
  }
  const Taps ht = make_taps(image.width, width, filter);
  // Only the rows the vertical pass reads are resampled horizontally.
  const int row0 = need_vertical ? vt.first.front() : 0;
  const int row1 = need_vertical ? vt.first.back() + vt.count.back() : image.height;
  RgbImage temp(width, row1 - row0);
  horizontal(image, row0, ht, temp);
  if (!need_vertical) return temp;
  RgbImage out(width, height);
  vertical(temp, row0, vt, out);
  return out;
} catch (...) {
  rethrow_as_error(fmt::format("image::resize: {}x{} to {}x{}", image.width, image.height, width, height));
}

}  // namespace rasr::image

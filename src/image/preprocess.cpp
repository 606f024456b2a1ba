// Reading images with OpenCV and the reference's resize / crop / normalise geometry.
#include <algorithm>
#include <cmath>
#include <string>
#include <system_error>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/image/preprocess.hpp"

namespace rasr::image {
namespace fs = std::filesystem;

namespace {

// Python's round() of a double: half to even.
int round_half_even(double v) { return static_cast<int>(std::nearbyint(v)); }

}  // namespace

// The public functions here and in resample.cpp turn what OpenCV or the allocator throws into a
// rasr::DependencyError naming the function and its image (rasr/dependency_error.hpp).
RgbImage read_rgb(const fs::path& path) try {
  std::error_code ec;
  // stat before open, as formats::require_regular_file does for the other readers (image may not
  // use formats): OpenCV's open would block on a FIFO.
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) throw InputError(path.string() + ": image file does not exist");
  if (!fs::is_regular_file(status)) {
    throw InputError(path.string() + (fs::is_directory(status) ? ": a directory" : ": a special file (FIFO, device)") +
                     ", not a regular file");
  }
  cv::Mat bgr;
  try {
    bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw InputError(path.string() + ": cannot decode image: " + e.what());
  }
  if (bgr.empty())
    throw InputError(path.string() + ": cannot decode image (unsupported format or corrupt file)");
  if (bgr.depth() != CV_8U) bgr.convertTo(bgr, CV_8U);
  RgbImage out(bgr.cols, bgr.rows);
  cv::Mat rgb(bgr.rows, bgr.cols, CV_8UC3, out.pixels.data());
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return out;
} catch (...) {
  rethrow_as_error(path.string() + ": image::read_rgb");
}

RgbImage crop(const RgbImage& image, int left, int top, int right, int bottom) try {
  if (left < 0 || top < 0 || right > image.width || bottom > image.height || left >= right ||
      top >= bottom)
    throw InvalidArgument("image::crop: box (" + std::to_string(left) + ", " +
                          std::to_string(top) + ", " + std::to_string(right) + ", " +
                          std::to_string(bottom) + ") is empty or outside the " +
                          std::to_string(image.width) + "x" + std::to_string(image.height) +
                          " image");
  RgbImage out(right - left, bottom - top);
  for (int y = 0; y < out.height; ++y)
    std::copy_n(image.row(top + y) + left * 3, out.width * 3, out.row(y));
  return out;
} catch (...) {
  rethrow_as_error(fmt::format("image::crop: a {}x{} image", image.width, image.height));
}

Geometry plan(int width, int height, const PreprocessOptions& options) {
  if (width <= 0 || height <= 0 || options.size <= 0 || options.patch_size <= 0)
    throw InvalidArgument("image::plan: image " + std::to_string(width) + "x" +
                          std::to_string(height) + ", size " + std::to_string(options.size) +
                          " and patch size " + std::to_string(options.patch_size) +
                          " must all be positive");
  Geometry g;
  const int long_side = std::max(width, height);
  g.filter = long_side > options.size ? Filter::lanczos : Filter::bicubic;
  // int(round(x * size / S)) in Python: exact products, one correctly rounded division.
  g.resized_width = round_half_even(static_cast<double>(width) * options.size / long_side);
  g.resized_height = round_half_even(static_cast<double>(height) * options.size / long_side);
  g.resize = g.resized_width != width || g.resized_height != height;

  const int w = g.resized_width, h = g.resized_height;
  const int cx = w / 2, cy = h / 2;
  const double half_w = ((2 * cx) / options.patch_size) * options.patch_size / 2.0;
  double half_h = ((2 * cy) / options.patch_size) * options.patch_size / 2.0;
  if (!options.square_ok && w == h) half_h = 3.0 * half_w / 4.0;
  // Pillow's crop rounds each coordinate half to even.
  g.left = round_half_even(cx - half_w);
  g.top = round_half_even(cy - half_h);
  g.right = round_half_even(cx + half_w);
  g.bottom = round_half_even(cy + half_h);
  if (g.width() <= 0 || g.height() <= 0)
    throw InvalidArgument("image::plan: a " + std::to_string(width) + "x" +
                          std::to_string(height) + " image at working size " +
                          std::to_string(options.size) + " leaves no whole " +
                          std::to_string(options.patch_size) + "-pixel patch");
  return g;
}

RgbImage prepare_rgb(const RgbImage& image, const PreprocessOptions& options) {
  const Geometry g = plan(image.width, image.height, options);
  if (!g.resize) return crop(image, g.left, g.top, g.right, g.bottom);
  const RgbImage resized = resize(image, g.resized_width, g.resized_height, g.filter);
  return crop(resized, g.left, g.top, g.right, g.bottom);
}

xt::xtensor<float, 4> normalize(const RgbImage& image) try {
  const std::size_t plane = static_cast<std::size_t>(image.width) * image.height;
  auto out = xt::xtensor<float, 4>::from_shape(
      {1, 3, static_cast<std::size_t>(image.height), static_cast<std::size_t>(image.width)});
  float* dst = out.data();
  for (std::size_t i = 0; i < plane; ++i) {
    for (std::size_t c = 0; c < 3; ++c) {
      // ToTensor then Normalize(0.5, 0.5), both in float32.
      const float unit = static_cast<float>(image.pixels[3 * i + c]) / 255.0f;
      dst[c * plane + i] = (unit - 0.5f) / 0.5f;
    }
  }
  return out;
} catch (...) {
  rethrow_as_error(fmt::format("image::normalize: a {}x{} image", image.width, image.height));
}

xt::xtensor<float, 4> preprocess(const RgbImage& image, const PreprocessOptions& options) {
  return normalize(prepare_rgb(image, options));
}

xt::xtensor<float, 4> load_image(const fs::path& path, const PreprocessOptions& options) {
  const RgbImage image = read_rgb(path);
  try {
    return preprocess(image, options);
  } catch (const InvalidArgument& e) {
    // e.g. an image smaller than one patch: name the file.
    throw InputError(path.string() + ": " + e.what());
  } catch (const DependencyError& e) {
    throw DependencyError(path.string() + ": " + e.what());
  }
}

}  // namespace rasr::image

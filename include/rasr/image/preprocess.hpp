#pragma once
// Image preprocessing for the backbone, identical to the reference (DUSt3R's load_images on
// Pillow): the long side is scaled to the working size (Pillow LANCZOS when shrinking, BICUBIC
// otherwise), the centre is cropped to multiples of the patch size, a square image is cropped to
// 4:3, and RGB values become (x/255 - 0.5)/0.5 in a (1, 3, H, W) float32 array.
//
//   xt::xtensor<float, 4> input = rasr::image::load_image("view.jpg", {/*size=*/512});
//
// Images are decoded by OpenCV (EXIF orientation applied, alpha dropped, grey expanded to RGB);
// the resampler is a re-implementation of Pillow's (separable convolution, support scaled by the
// downscale factor, 22-bit fixed-point coefficients, horizontal pass first, 8-bit intermediate),
// so results match Pillow's bit for bit on the same decoded pixels.
#include <cstdint>
#include <filesystem>
#include <vector>

#include "rasr/array.hpp"

namespace rasr::image {

// 8-bit RGB, row-major, 3 interleaved channels.
struct RgbImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  // height * width * 3

  RgbImage() = default;
  RgbImage(int w, int h) : width(w), height(h), pixels(static_cast<std::size_t>(w) * h * 3, 0) {}
  std::uint8_t* row(int y) noexcept { return pixels.data() + static_cast<std::size_t>(y) * width * 3; }
  const std::uint8_t* row(int y) const noexcept {
    return pixels.data() + static_cast<std::size_t>(y) * width * 3;
  }
};

enum class Filter {
  bicubic,  // Pillow's BICUBIC (a = -0.5), support 2
  lanczos,  // Pillow's LANCZOS (3-lobed), support 3
};

// Decodes an image file as RGB. Throws rasr::InputError naming the file when it does not exist or
// cannot be decoded.
RgbImage read_rgb(const std::filesystem::path& path);

// Pillow's Image.resize((width, height), filter) of an RGB image. A same-size resize is a copy.
// Throws rasr::InvalidArgument for a non-positive size or an empty image.
RgbImage resize(const RgbImage& image, int width, int height, Filter filter);

// The pixels inside [left, right) x [top, bottom), which must lie within the image
// (rasr::InvalidArgument otherwise).
RgbImage crop(const RgbImage& image, int left, int top, int right, int bottom);

struct PreprocessOptions {
  int size = 512;          // long side after resizing
  int patch_size = 16;     // the crop is a multiple of this on both sides
  bool square_ok = false;  // keep square images square instead of cropping them to 4:3
};

// Where preprocessing resizes and crops an image of the given size.
struct Geometry {
  int resized_width = 0, resized_height = 0;
  Filter filter = Filter::lanczos;
  bool resize = false;  // false when the size already matches (no resampling)
  int left = 0, top = 0, right = 0, bottom = 0;  // crop box in the resized image
  int width() const noexcept { return right - left; }
  int height() const noexcept { return bottom - top; }
};

// The reference's geometry: scale = size / max(W, H) with round-half-even sizes, LANCZOS when
// shrinking and BICUBIC otherwise, then a centre crop of ((2*cx) // patch) * patch per side
// (cx = W // 2), and a 4:3 crop of square images. Throws rasr::InvalidArgument when the result
// would be empty (image or working size smaller than a patch).
Geometry plan(int width, int height, const PreprocessOptions& options = {});

// Resize and crop, still 8-bit RGB.
RgbImage prepare_rgb(const RgbImage& image, const PreprocessOptions& options = {});

// (x/255 - 0.5)/0.5 in float32, shaped (1, 3, H, W).
xt::xtensor<float, 4> normalize(const RgbImage& image);

// prepare_rgb + normalize.
xt::xtensor<float, 4> preprocess(const RgbImage& image, const PreprocessOptions& options = {});

// read_rgb + preprocess.
xt::xtensor<float, 4> load_image(const std::filesystem::path& path, const PreprocessOptions& options = {});

}  // namespace rasr::image

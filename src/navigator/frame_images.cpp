#include "frame_images.hpp"

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

#include "rasr/array.hpp"

namespace rasr::navigator_detail {
namespace fs = std::filesystem;

// Re-throws the InputError in flight with `prefix` before its message, keeping its reason.
[[noreturn]] void rethrow_with_prefix(const std::string& prefix) {
  try {
    throw;
  } catch (const FrameError& e) {
    throw FrameError(e.reason(), prefix + e.what());
  } catch (const InputError& e) {
    throw InputError(prefix + e.what());
  }
}

// A view as the 8-bit RGB image the reference's PIL convert('RGB') gives: channel copies (grey
// replicated, alpha dropped), the same bytes OpenCV's cvtColor gives for these conversions.
image::RgbImage to_rgb(const ImageView& view, const char* which) {
  if (view.data == nullptr || view.width <= 0 || view.height <= 0) {
    throw FrameError("bad_image", fmt::format("{} image is empty ({}x{}{})", which, view.width, view.height,
                                              view.data ? "" : ", no data"));
  }
  const int channels = channel_count(view.format);
  const std::ptrdiff_t stride = view.row_bytes();
  if (stride < static_cast<std::ptrdiff_t>(view.width) * channels) {
    throw FrameError("bad_image", fmt::format("{} image: stride {} bytes is shorter than a row of {} {} pixels ({} bytes)", which,
                                 stride, view.width, pixel_format_name(view.format), view.width * channels));
  }
  // Where R, G and B sit within a pixel.
  const bool bgr = view.format == PixelFormat::bgr8 || view.format == PixelFormat::bgra8;
  const int r = channels == 1 ? 0 : (bgr ? 2 : 0), g = channels == 1 ? 0 : 1, b = channels == 1 ? 0 : (bgr ? 0 : 2);
  image::RgbImage out(view.width, view.height);
  std::uint8_t* dst = out.pixels.data();
  for (int y = 0; y < view.height; ++y) {
    const std::uint8_t* src = view.data + static_cast<std::ptrdiff_t>(y) * stride;
    for (int x = 0; x < view.width; ++x, src += channels, dst += 3) {
      dst[0] = src[r];
      dst[1] = src[g];
      dst[2] = src[b];
    }
  }
  return out;
}

bool same_pixels(const image::RgbImage& a, const image::RgbImage& b) {
  return a.width == b.width && a.height == b.height && a.pixels == b.pixels;
}

// Decoded exactly as the tools decode it (rasr::image::read_rgb), so both agree.
image::RgbImage read_image(const fs::path& path, const char* which) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw FrameError("image_not_found", fmt::format("{} image not found: {}", which, path.string()));
  try {
    return image::read_rgb(path);
  } catch (const Error& e) {
    throw FrameError("undecodable_image", fmt::format("{} image {} could not be decoded: {}", which, path.string(), e.what()));
  }
}

// Preprocessing of one view; `which` ("current", "goal") names it in the error.
xt::xtensor<float, 4> preprocess_view(const image::RgbImage& rgb, int size, const char* which) {
  image::PreprocessOptions prep;
  prep.size = size;
  try {
    return image::preprocess(rgb, prep);
  } catch (const Error& e) {
    throw FrameError("bad_image",
                     fmt::format("{} image ({}x{}) cannot be preprocessed: {}", which, rgb.width, rgb.height, e.what()));
  }
}

void require_same_input(const xt::xtensor<float, 4>& current, int current_w, int current_h,
                        const std::array<std::size_t, 4>& goal_shape, int goal_w, int goal_h) {
  if (current.shape() == goal_shape) return;
  throw FrameError("aspect_ratio",
                   fmt::format("current image {}x{} and goal image {}x{} preprocess to different sizes ({} vs {}); "
                               "both views must have the same aspect ratio (NavigatorConfig::aspect: crop or letterbox "
                               "adapts the current view)",
                               current_w, current_h, goal_w, goal_h, format_shape(current.shape()),
                               format_shape(goal_shape)));
}

// The current view adapted to the goal's width x height by the aspect policy (crop or letterbox).
image::RgbImage fit_to_goal(const image::RgbImage& rgb, int goal_w, int goal_h, AspectPolicy policy) {
  const cv::Mat src(rgb.height, rgb.width, CV_8UC3, const_cast<std::uint8_t*>(rgb.pixels.data()));
  image::RgbImage out(goal_w, goal_h);
  cv::Mat dst(goal_h, goal_w, CV_8UC3, out.pixels.data());
  if (policy == AspectPolicy::crop) {
    // The largest centred window of the goal's aspect ratio.
    int w = rgb.width, h = static_cast<int>(std::lround(static_cast<double>(rgb.width) * goal_h / goal_w));
    if (h > rgb.height) {
      h = rgb.height;
      w = static_cast<int>(std::lround(static_cast<double>(rgb.height) * goal_w / goal_h));
    }
    w = std::max(1, std::min(w, rgb.width));
    h = std::max(1, std::min(h, rgb.height));
    const cv::Rect window((rgb.width - w) / 2, (rgb.height - h) / 2, w, h);
    cv::resize(src(window), dst, dst.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    const double scale = std::min(static_cast<double>(goal_w) / rgb.width, static_cast<double>(goal_h) / rgb.height);
    const int w = std::max(1, std::min(goal_w, static_cast<int>(std::lround(rgb.width * scale))));
    const int h = std::max(1, std::min(goal_h, static_cast<int>(std::lround(rgb.height * scale))));
    cv::resize(src, dst(cv::Rect((goal_w - w) / 2, (goal_h - h) / 2, w, h)), cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
  }
  return out;
}

}  // namespace rasr::navigator_detail

#pragma once
// rasr::ImageView: a borrowed 8-bit image buffer, as a camera driver or a ROS
// sensor_msgs/Image hands it over, without OpenCV.
//
//   const std::optional<rasr::PixelFormat> format = rasr::parse_pixel_format(msg.encoding);
//   if (!format) return;  // an encoding rasr does not read (e.g. 16UC1, yuv422): skip or convert
//   rasr::ImageView view{msg.data.data(), int(msg.width), int(msg.height), std::ptrdiff_t(msg.step), *format};
//   rasr::Command cmd = nav.navigate(view);
//
// The formats are ROS's encodings of the same names; the channel order is the name's
// (rgb8: R, G, B per pixel; bgr8: OpenCV's order). Alpha is ignored, mono8 is replicated into
// the three colour channels (as PIL's convert('RGB') and OpenCV's GRAY2RGB do). Rows are
// stride_bytes apart (ROS's `step`, cv::Mat::step); 0 means tightly packed. The view does not
// own the pixels: they must stay valid for the call.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace rasr {

enum class PixelFormat { rgb8, bgr8, rgba8, bgra8, mono8 };

constexpr int channel_count(PixelFormat format) noexcept {
  switch (format) {
    case PixelFormat::rgba8:
    case PixelFormat::bgra8: return 4;
    case PixelFormat::mono8: return 1;
    case PixelFormat::rgb8:
    case PixelFormat::bgr8: break;
  }
  return 3;
}

constexpr const char* pixel_format_name(PixelFormat format) noexcept {
  switch (format) {
    case PixelFormat::bgr8: return "bgr8";
    case PixelFormat::rgba8: return "rgba8";
    case PixelFormat::bgra8: return "bgra8";
    case PixelFormat::mono8: return "mono8";
    case PixelFormat::rgb8: break;
  }
  return "rgb8";
}

// A ROS encoding name ("rgb8", "bgr8", "rgba8", "bgra8", "mono8"); empty for any other.
inline std::optional<PixelFormat> parse_pixel_format(std::string_view name) noexcept {
  for (PixelFormat f : {PixelFormat::rgb8, PixelFormat::bgr8, PixelFormat::rgba8, PixelFormat::bgra8, PixelFormat::mono8})
    if (name == pixel_format_name(f)) return f;
  return std::nullopt;
}

struct ImageView {
  const std::uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride_bytes = 0;  // bytes from one row to the next; 0: width * channels
  PixelFormat format = PixelFormat::rgb8;

  std::ptrdiff_t row_bytes() const noexcept {
    return stride_bytes != 0 ? stride_bytes : static_cast<std::ptrdiff_t>(width) * channel_count(format);
  }
};

}  // namespace rasr

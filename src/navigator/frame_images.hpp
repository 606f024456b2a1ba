#pragma once
// The navigator's frame handling, shared by its sources: the bad-frame error with its reason code
// and a view or file as the RGB image the model preprocesses (frame_images.cpp).
#include <array>
#include <cstddef>
#include <filesystem>
#include <string>
#include <utility>

#include <xtensor/xtensor.hpp>

#include "rasr/error.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/image_view.hpp"
#include "rasr/navigator/navigator.hpp"

namespace rasr::navigator_detail {

// A bad frame, with the reason code a failed Command carries (rasr/command.hpp). An InputError,
// so the throwing forms of navigate() keep their error class.
class FrameError : public InputError {
 public:
  FrameError(std::string reason, const std::string& what) : InputError(what), reason_(std::move(reason)) {}
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string reason_;
};

// Re-throws the InputError in flight with `prefix` before its message, keeping its reason.
[[noreturn]] void rethrow_with_prefix(const std::string& prefix);

// A view as the 8-bit RGB image the reference's PIL convert('RGB') gives: channel copies (grey
// replicated, alpha dropped), the same bytes OpenCV's cvtColor gives for these conversions.
image::RgbImage to_rgb(const ImageView& view, const char* which);
bool same_pixels(const image::RgbImage& a, const image::RgbImage& b);
// Decoded exactly as the tools decode it (rasr::image::read_rgb), so both agree.
image::RgbImage read_image(const std::filesystem::path& path, const char* which);

// Preprocessing of one view; `which` ("current", "goal") names it in the error.
xt::xtensor<float, 4> preprocess_view(const image::RgbImage& rgb, int size, const char* which);
void require_same_input(const xt::xtensor<float, 4>& current, int current_w, int current_h,
                        const std::array<std::size_t, 4>& goal_shape, int goal_w, int goal_h);
// The current view adapted to the goal's width x height by the aspect policy (crop or letterbox).
image::RgbImage fit_to_goal(const image::RgbImage& rgb, int goal_w, int goal_h, AspectPolicy policy);

}  // namespace rasr::navigator_detail

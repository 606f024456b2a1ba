#pragma once
// Opt-in OpenCV adaptor for rasr::Navigator: cv::Mat images as rasr::ImageView. navigator.hpp
// itself has no OpenCV; include this header where the images already are cv::Mat. With the shared
// librasr_navigator.so (BUILD_SHARED_LIBS), link OpenCV yourself: rasr::navigator passes none on.
//
//   #include "rasr/navigator/opencv.hpp"
//   rasr::Command cmd = rasr::navigate(nav, current_bgr, goal_bgr);   // cv::imread's order
//   nav.set_goal(rasr::image_view(goal_bgr, "goal"));
//
// A cv::Mat is taken in OpenCV's channel order: 1 channel mono8, 3 bgr8, 4 bgra8; its row step
// is the stride, so ROI sub-matrices work without a copy.
#include <opencv2/core.hpp>

#include <string>

#include "rasr/error.hpp"
#include "rasr/image_view.hpp"
#include "rasr/navigator/navigator.hpp"

namespace rasr {

// A view of `mat` (no copy). `which` names the image in errors ("current", "goal"). Throws
// rasr::InputError for an empty matrix, a depth other than 8 bits or 2 or more than 4 channels.
inline ImageView image_view(const cv::Mat& mat, const char* which = "input") {
  if (mat.empty()) throw InputError(std::string(which) + " image is empty");
  if (mat.depth() != CV_8U || mat.dims != 2) {
    throw InputError(std::string(which) + " image has an unsupported pixel type (OpenCV depth " +
                     std::to_string(mat.depth()) + ", " + std::to_string(mat.channels()) +
                     " channels): use 8-bit grey, BGR or BGRA (what cv::imread gives)");
  }
  ImageView view;
  switch (mat.channels()) {
    case 1: view.format = PixelFormat::mono8; break;
    case 3: view.format = PixelFormat::bgr8; break;
    case 4: view.format = PixelFormat::bgra8; break;
    default:
      throw InputError(std::string(which) + " image has " + std::to_string(mat.channels()) +
                       " channels: use 1 (grey), 3 (BGR) or 4 (BGRA)");
  }
  view.data = mat.ptr<std::uint8_t>(0);
  view.width = mat.cols;
  view.height = mat.rows;
  view.stride_bytes = static_cast<std::ptrdiff_t>(mat.step[0]);
  return view;
}

// Navigator::navigate and set_goal for cv::Mat images.
inline Command navigate(const Navigator& nav, const cv::Mat& current_bgr, const cv::Mat& goal_bgr,
                        NavigationTrace* trace = nullptr) {
  return nav.navigate(image_view(current_bgr, "current"), image_view(goal_bgr, "goal"), trace);
}
inline Command navigate(const Navigator& nav, const cv::Mat& current_bgr, NavigationTrace* trace = nullptr) {
  return nav.navigate(image_view(current_bgr, "current"), trace);
}
inline void set_goal(Navigator& nav, const cv::Mat& goal_bgr) { nav.set_goal(image_view(goal_bgr, "goal")); }

}  // namespace rasr

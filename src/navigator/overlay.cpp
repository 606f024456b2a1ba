#include "rasr/navigator/overlay.hpp"

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/image/preprocess.hpp"
#include "rasr/io/output_file.hpp"

namespace rasr {
namespace fs = std::filesystem;

namespace {

// Text with a dark outline, readable on any background.
void label(cv::Mat& img, const std::string& text, int line, double scale) {
  const cv::Point at(8, static_cast<int>((line + 1) * 22 * scale));
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.55 * scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, 0.55 * scale, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace

void write_command_overlay(const fs::path& current, const Command& c, const fs::path& out) {
  // Decoded as the navigator decodes it (and without OpenCV's messages on stderr).
  image::RgbImage rgb;
  try {
    rgb = image::read_rgb(current);
  } catch (const Error& e) {
    throw InputError(current.string() + ": write_command_overlay: the image could not be decoded: " + e.what());
  }
  try {
    cv::Mat img;
    cv::cvtColor(cv::Mat(rgb.height, rgb.width, CV_8UC3, rgb.pixels.data()), img, cv::COLOR_RGB2BGR);
    const double scale = std::max(0.6, std::min(img.cols, img.rows) / 360.0);
    const cv::Scalar colour = c.status == CommandStatus::ok          ? cv::Scalar(80, 220, 80)
                              : c.status == CommandStatus::same_view ? cv::Scalar(255, 200, 80)
                              : c.status == CommandStatus::degraded  ? cv::Scalar(0, 190, 255)
                                                                     : cv::Scalar(60, 60, 230);
    std::vector<std::string> lines;
    std::string status = status_name(c.status);
    for (std::size_t i = 0; i < c.reasons.size(); ++i) status += (i ? ", " : ": ") + c.reasons[i];
    if (c.arrived) status += " (arrived)";
    if (c.has_motion() || c.status == CommandStatus::same_view) {
      const double pi = 3.141592653589793;
      const double rad = c.heading_deg * pi / 180.0;
      // From the image centre: up is straight ahead, leaning right for positive headings; a
      // negative distance points the other way (fly backwards along the heading).
      const cv::Point base(img.cols / 2, img.rows / 2);
      const double len = 0.5 * img.rows * (0.3 + 0.6 * std::min(1.0, std::fabs(c.distance_m) / 50.0));
      const double dir = c.distance_m < 0 ? -1.0 : 1.0;
      const cv::Point tip(base.x + static_cast<int>(dir * len * std::sin(rad)),
                          base.y - static_cast<int>(dir * len * std::cos(rad)));
      if (c.status != CommandStatus::same_view) {
        const int thick = std::max(2, static_cast<int>(3 * scale));
        cv::arrowedLine(img, base, tip, cv::Scalar(0, 0, 0), thick + 4, cv::LINE_AA, 0, 0.15);
        cv::arrowedLine(img, base, tip, colour, thick, cv::LINE_AA, 0, 0.15);
      }
      lines.push_back(fmt::format("heading {:+.0f} deg  distance {:+.1f} m", c.heading_deg, c.distance_m));
      if (c.distance_interval_m)
        lines.push_back(fmt::format("distance in [{:+.1f}, {:+.1f}] m", c.distance_interval_m->lo,
                                    c.distance_interval_m->hi));
      if (c.heading_interval_deg)
        lines.push_back(fmt::format("heading in [{:+.1f}, {:+.1f}] deg", c.heading_interval_deg->lo,
                                    c.heading_interval_deg->hi));
    }
    lines.push_back(status);
    for (std::size_t i = 0; i < lines.size(); ++i) label(img, lines[i], static_cast<int>(i), scale);
    cv::rectangle(img, cv::Rect(0, 0, img.cols, img.rows), colour, std::max(2, static_cast<int>(2 * scale)));

    std::vector<unsigned char> png;
    if (!cv::imencode(".png", img, png)) throw InputError(out.string() + ": write_command_overlay: PNG encoding failed");
    io::write_file(out, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
  } catch (...) {
    rethrow_as_error("write_command_overlay: " + out.string());
  }
}

}  // namespace rasr

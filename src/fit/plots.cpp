// Report plots drawn with OpenCV: grouped bars of the relative distance error per true-distance
// bin, and the bucket x head mixture-weight heat map. Written as PNG via a temporary name.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/io/output_file.hpp"

namespace rasr::fit {
namespace {

const cv::Scalar kBlack(0, 0, 0), kGrey(150, 150, 150), kLight(225, 225, 225), kWhite(255, 255, 255);
const cv::Scalar kMethod(180, 119, 31);   // blue (BGR)
const cv::Scalar kBaseline(14, 127, 255); // orange
const cv::Scalar kReduction(44, 160, 44); // green
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale, const cv::Scalar& colour, int align = 0,
          int thickness = 1) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(s, kFont, scale, thickness, &baseline);
  if (align == 1) at.x -= size.width / 2;   // centred
  if (align == 2) at.x -= size.width;       // right-aligned
  cv::putText(img, s, at, kFont, scale, colour, thickness, cv::LINE_AA);
}

void save_png(const std::filesystem::path& png, const cv::Mat& img) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", img, bytes)) throw DependencyError(png.string() + ": OpenCV (cv::imencode): PNG encoding failed");
  io::write_file(png, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

double nice_ceiling(double v) {
  if (!(v > 0)) return 1;
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= v) return m * p;
  return 10 * p;
}

}  // namespace

// Both plots turn OpenCV's cv::Exception into a rasr::DependencyError naming the file.
void plot_distance_bins(const std::filesystem::path& png, const BinComparison& bins, const std::string& method_label,
                        const std::string& baseline_label) try {
  const std::size_t n = bins.counts.size();
  if (n == 0) throw InvalidArgument("fit::plot_distance_bins: no bins");
  const int width = 1100, height = 640, left = 95, right = 95, top = 80, bottom = 110;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  const int pw = width - left - right, ph = height - top - bottom;
  double ymax = 0;
  for (std::size_t j = 0; j < n; ++j) ymax = std::max({ymax, bins.method_error[j], bins.baseline_error[j]});
  ymax = nice_ceiling(ymax * 1.1);
  auto ypix = [&](double v) { return top + ph - static_cast<int>(std::lround(v / ymax * ph)); };
  // Grid and left axis (relative error).
  for (int t = 0; t <= 5; ++t) {
    const double v = ymax * t / 5.0;
    const int y = ypix(v);
    cv::line(img, {left, y}, {left + pw, y}, kLight, 1);
    text(img, fmt::format("{:.3g}", v), {left - 8, y + 5}, 0.45, kBlack, 2);
  }
  // Right axis: relative reduction in percent, from -50 % to 100 %.
  const double rmin = -50, rmax = 100;
  auto rpix = [&](double pct) { return top + ph - static_cast<int>(std::lround((pct - rmin) / (rmax - rmin) * ph)); };
  for (double pct = rmin; pct <= rmax + 1e-9; pct += 25) {
    text(img, fmt::format("{:.0f}%", pct), {left + pw + 8, rpix(pct) + 5}, 0.45, kReduction);
  }
  cv::line(img, {left + pw, rpix(0)}, {left + pw + 5, rpix(0)}, kReduction, 1);
  const double slot = static_cast<double>(pw) / static_cast<double>(n);
  const int bar = static_cast<int>(slot * 0.32);
  std::vector<cv::Point> reduction_points;
  for (std::size_t j = 0; j < n; ++j) {
    const int cx = left + static_cast<int>(slot * (static_cast<double>(j) + 0.5));
    if (bins.counts[j] > 0) {
      cv::rectangle(img, {cx - bar, ypix(bins.method_error[j])}, {cx, ypix(0)}, kMethod, cv::FILLED);
      cv::rectangle(img, {cx, ypix(bins.baseline_error[j])}, {cx + bar, ypix(0)}, kBaseline, cv::FILLED);
      const double pct = 100.0 * bins.reduction[j];
      const cv::Point p(cx, rpix(std::clamp(pct, rmin, rmax)));
      reduction_points.push_back(p);
      text(img, fmt::format("{:+.0f}%", pct), {cx, std::max(top + 14, p.y - 10)}, 0.45, kReduction, 1, 1);
    }
    text(img, fmt::format("{:g}-{:g}", bins.edges[j], bins.edges[j + 1]), {cx, top + ph + 22}, 0.45, kBlack, 1);
    text(img, fmt::format("n={}", bins.counts[j]), {cx, top + ph + 42}, 0.38, kGrey, 1);
  }
  for (std::size_t k = 1; k < reduction_points.size(); ++k) {
    cv::line(img, reduction_points[k - 1], reduction_points[k], kReduction, 2, cv::LINE_AA);
  }
  for (const auto& p : reduction_points) cv::circle(img, p, 4, kReduction, cv::FILLED, cv::LINE_AA);
  cv::rectangle(img, {left, top}, {left + pw, top + ph}, kBlack, 1);
  text(img, "relative distance error per true-distance bin (held-out scenes)", {width / 2, 32}, 0.7, kBlack, 1, 2);
  text(img, "true |distance| bin (m)", {left + pw / 2, height - 40}, 0.55, kBlack, 1);
  // Axis titles: left (rotated text is not available in OpenCV, so stack the label above the axis).
  text(img, "mean |d^-d|/max(|d|,0.5)", {left - 85, top - 14}, 0.45, kBlack);
  text(img, "reduction", {left + pw + 90, top - 14}, 0.45, kReduction, 2);
  // Legend.
  const int ly = height - 16;
  cv::rectangle(img, {left, ly - 12}, {left + 18, ly}, kMethod, cv::FILLED);
  text(img, method_label, {left + 24, ly}, 0.45, kBlack);
  cv::rectangle(img, {left + 330, ly - 12}, {left + 348, ly}, kBaseline, cv::FILLED);
  text(img, baseline_label, {left + 354, ly}, 0.45, kBlack);
  cv::line(img, {left + 640, ly - 6}, {left + 665, ly - 6}, kReduction, 2);
  text(img, "reduction 1 - RASR/baseline (right)", {left + 672, ly}, 0.45, kBlack);
  save_png(png, img);
} catch (...) {
  rethrow_as_error(png.string() + ": fit::plot_distance_bins");
}

void plot_weight_heatmap(const std::filesystem::path& png, const ConvexStacker<double>& stacker,
                         const std::vector<std::string>& head_names) try {
  const std::size_t rows = stacker.buckets(), cols = stacker.heads();
  if (rows == 0 || cols == 0) throw InvalidArgument("fit::plot_weight_heatmap: empty stacker");
  const int cell_w = 150, cell_h = 56, left = 230, top = 90, bar_w = 24;
  const int width = left + static_cast<int>(cols) * cell_w + 140;
  const int height = top + static_cast<int>(rows) * cell_h + 60;
  cv::Mat img(height, width, CV_8UC3, kWhite);
  // Viridis-like ramp via OpenCV's colormap on a 0..255 index.
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) ramp.at<unsigned char>(0, i) = static_cast<unsigned char>(i);
  cv::Mat colours;
  cv::applyColorMap(ramp, colours, cv::COLORMAP_VIRIDIS);
  auto colour = [&](double w) {
    const int idx = std::clamp(static_cast<int>(std::lround(w * 255.0)), 0, 255);
    const cv::Vec3b c = colours.at<cv::Vec3b>(0, idx);
    return cv::Scalar(c[0], c[1], c[2]);
  };
  const auto& b = stacker.boundaries();
  for (std::size_t r = 0; r < rows; ++r) {
    const int y = top + static_cast<int>(r) * cell_h;
    const std::string lo = r == 0 ? "0" : fmt::format("{:.1f}", b[r - 1]);
    const std::string hi = r + 1 == rows ? "inf" : fmt::format("{:.1f}", b[r]);
    text(img, fmt::format("bucket {}: [{}, {})", r, lo, hi), {left - 12, y + cell_h / 2 + 6}, 0.5, kBlack, 2);
    for (std::size_t c = 0; c < cols; ++c) {
      const int x = left + static_cast<int>(c) * cell_w;
      const double w = stacker.weights()[r][c];
      cv::rectangle(img, {x, y}, {x + cell_w, y + cell_h}, colour(w), cv::FILLED);
      cv::rectangle(img, {x, y}, {x + cell_w, y + cell_h}, kWhite, 1);
      text(img, fmt::format("{:.3f}", w), {x + cell_w / 2, y + cell_h / 2 + 6}, 0.55, w > 0.6 ? kBlack : kWhite, 1, 1);
    }
  }
  for (std::size_t c = 0; c < cols; ++c) {
    const std::string name = c < head_names.size() ? head_names[c] : fmt::format("head{}", c);
    text(img, name, {left + static_cast<int>(c) * cell_w + cell_w / 2, top - 12}, 0.5, kBlack, 1);
  }
  text(img, "convex mixture weights per range bucket (gate |" + stacker.gate().name() + "|, metres)", {width / 2, 34},
       0.65, kBlack, 1, 2);
  // Colour bar.
  const int bx = left + static_cast<int>(cols) * cell_w + 40, by = top, bh = static_cast<int>(rows) * cell_h;
  for (int y = 0; y < bh; ++y) {
    cv::line(img, {bx, by + y}, {bx + bar_w, by + y}, colour(1.0 - static_cast<double>(y) / (bh - 1)), 1);
  }
  cv::rectangle(img, {bx, by}, {bx + bar_w, by + bh}, kBlack, 1);
  for (double v : {0.0, 0.25, 0.5, 0.75, 1.0}) {
    const int y = by + static_cast<int>(std::lround((1.0 - v) * (bh - 1)));
    text(img, fmt::format("{:.2f}", v), {bx + bar_w + 6, y + 5}, 0.42, kBlack);
  }
  text(img, "weight", {bx + bar_w / 2, by + bh + 24}, 0.45, kBlack, 1);
  save_png(png, img);
} catch (...) {
  rethrow_as_error(png.string() + ": fit::plot_weight_heatmap");
}

}  // namespace rasr::fit

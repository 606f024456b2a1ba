// rasr::write_command_overlay: the PNG rasr-run --overlay writes.
#include <catch2/catch.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>

#include "rasr/error.hpp"
#include "rasr/navigator/overlay.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = RASR_TEST_DATA;

fs::path scratch_dir() {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_navigator_overlay";
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST_CASE("write_command_overlay: a PNG of the view with the command drawn on it", "[navigator][overlay]") {
  const fs::path dir = scratch_dir();
  const fs::path pa = kData / "mast3r" / "image_a.png";
  rasr::Command cmd;
  cmd.heading_deg = 40;
  cmd.distance_m = -7.5;
  cmd.distance_interval_m = rasr::Interval{-10.0, -4.0};
  rasr::write_command_overlay(pa, cmd, dir / "a.png");
  const cv::Mat drawn = cv::imread((dir / "a.png").string(), cv::IMREAD_COLOR), original = cv::imread(pa.string(), cv::IMREAD_COLOR);
  REQUIRE(drawn.size() == original.size());
  cv::Mat diff;
  cv::absdiff(drawn, original, diff);
  CHECK(cv::countNonZero(diff.reshape(1)) > 100);  // something was drawn
  CHECK(fs::directory_iterator(dir) != fs::directory_iterator());
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().filename().string()[0] != '.');  // no temporary left
  std::ofstream(dir / "text.png") << "not a png";
  CHECK_THROWS_AS(rasr::write_command_overlay(dir / "text.png", cmd, dir / "t.png"), rasr::InputError);
  CHECK_NOTHROW(rasr::write_command_overlay(pa, rasr::Command::failed("undecodable_image", "x"), dir / "f.png"));
}

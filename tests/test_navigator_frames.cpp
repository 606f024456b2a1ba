// rasr/navigator/frames.hpp without a model: the JSON line of a trace (parsed back by
// nlohmann::json and compared with the trace's fields), and the folder watch of rasr-run.
#include <catch2/catch.hpp>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/navigator/frames.hpp"

namespace fs = std::filesystem;

namespace {

rasr::NavigationTrace sample_trace() {
  rasr::NavigationTrace t;
  t.candidates = {12.25, -3.5, 7.0, 0.125};
  t.head_names = {"distance_head_a", "b\"quoted\"", "c", "d"};
  t.phi = 123.4567891;
  t.geometric.ab.yaw_deg = -75.25;
  t.geometric.ba.yaw_deg = 74.75;
  t.geometric.ab.inliers = 150;
  t.geometric.ba.inliers = 149;
  t.geometric.distance_geo = -12.375;
  t.calibration.bucket = 3;
  t.calibration.gate = 12.25;
  t.calibration.stacked = 9.123456789;
  t.calibration.spread = 5.5;
  t.calibration.regime.bucket = 3;
  t.calibration.regime.positive = false;
  t.calibration.regime.segment = 2;
  t.calibration.decoded = true;
  t.calibration.label_step = -18;
  t.input_size = {96, 128};
  t.heads_kernel = "avx2_fma";
  t.attention_kernel = "oneDNN matmul products, avx2 softmax";
  t.timings.backbone = 1.5;
  t.timings.descriptor = 0.025;
  t.timings.total = 1.6;
  return t;
}

void touch(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

}  // namespace

TEST_CASE("command_json: one JSON object per line with the command, and the trace when verbose") {
  rasr::Command cmd;
  cmd.heading_deg = -40.0;
  cmd.distance_m = 17.5;
  cmd.heading_continuous_deg = -36.5;
  cmd.distance_continuous_m = 18.25;
  cmd.candidate_spread_m = 5.5;
  cmd.inlier_fraction = 0.875;
  cmd.status = rasr::CommandStatus::degraded;
  cmd.replaced_values = 3;
  cmd.reasons = {"replaced_values", "wide_interval"};
  cmd.distance_interval_m = rasr::Interval{12.0, 25.5};
  cmd.heading_interval_deg = rasr::Interval{-60.0, -15.0};
  rasr::NavigationTrace t = sample_trace();
  t.relative_pose = rasr::heading::BodyPose{0.25, {3, 4, 0}, {0.6, 0.8, 0}};
  const std::string file = "frames/a \"b\"\\c\t.jpg";  // quotes, a backslash and a control character

  const std::string plain = rasr::command_json(file, cmd, t, {});
  REQUIRE(plain.back() == '\n');
  CHECK(plain.find('\n') == plain.size() - 1);
  const auto j = nlohmann::json::parse(plain);
  CHECK(j.size() == 13);
  CHECK(j["current"] == file);
  CHECK(j["heading_deg"].get<double>() == cmd.heading_deg);
  CHECK(j["distance_m"].get<double>() == cmd.distance_m);
  // The status fields are always there, not only with --verbose.
  CHECK(j["status"] == "degraded");
  CHECK(j["heading_continuous_deg"].get<double>() == cmd.heading_continuous_deg);
  CHECK(j["distance_continuous_m"].get<double>() == cmd.distance_continuous_m);
  CHECK(j["candidate_spread_m"].get<double>() == cmd.candidate_spread_m);
  CHECK(j["inlier_fraction"].get<double>() == 0.875);
  CHECK(j["replaced_values"] == 3);
  CHECK(j["reasons"] == nlohmann::json({"replaced_values", "wide_interval"}));
  CHECK(j["distance_interval_m"] == nlohmann::json({12.0, 25.5}));
  CHECK(j["heading_interval_deg"] == nlohmann::json({-60.0, -15.0}));
  CHECK(j["arrived"] == false);
  CHECK_FALSE(j.contains("relative_pose_rep103"));  // verbose only
  const auto same = nlohmann::json::parse(rasr::command_json(file, rasr::Command::same_view(), t, {}));
  CHECK(same["status"] == "same_view");
  CHECK(same["inlier_fraction"].is_null());
  CHECK(same["distance_interval_m"].is_null());
  CHECK(same["reasons"] == nlohmann::json::array());
  CHECK(same["arrived"] == true);
  // No command: failed (with its reason) and cancelled lines.
  const auto failed = nlohmann::json::parse(
      rasr::command_json(file, rasr::Command::failed("undecodable_image", "f.png: could not be decoded"), t, {}));
  CHECK(failed == nlohmann::json({{"current", file}, {"status", "failed"}, {"reasons", {"undecodable_image"}},
                                  {"error", "f.png: could not be decoded"}}));
  CHECK(nlohmann::json::parse(rasr::command_json(file, rasr::Command::cancelled(), t, {})) ==
        nlohmann::json({{"current", file}, {"status", "cancelled"}}));

  rasr::CommandJsonOptions o;
  o.verbose = true;
  o.decoder = true;
  const auto v = nlohmann::json::parse(rasr::command_json(file, cmd, t, o));
  CHECK(v["self_pair"] == false);
  CHECK(v["relative_pose_rep103"] == nlohmann::json({{"yaw_rad", 0.25}, {"direction", {0.6, 0.8, 0.0}}}));
  for (std::size_t i = 0; i < t.candidates.size(); ++i) CHECK(v["candidates"][t.head_names[i]] == t.candidates[i]);
  CHECK(v["phi_deg"].get<double>() == Approx(t.phi).margin(5e-7));
  CHECK(v["geometric"]["yaw_ab_deg"] == t.geometric.ab.yaw_deg);
  CHECK(v["geometric"]["inliers_ba"] == t.geometric.ba.inliers);
  CHECK(v["geometric"]["distance_geo_m"] == -12.375);
  CHECK(v["bucket"] == t.calibration.bucket);
  CHECK(v["stacked_m"].get<double>() == Approx(t.calibration.stacked).margin(5e-10));
  CHECK(v["regime"] == nlohmann::json({{"bucket", 3}, {"sign", "neg"}, {"segment", 2}}));
  CHECK(v["decoder"] == nlohmann::json({{"decoded", true}, {"label_step", -18}}));
  CHECK(v["input_size"] == nlohmann::json({96, 128}));
  CHECK(v["kernels"] == nlohmann::json({{"heads", "avx2_fma"}, {"attention", "oneDNN matmul products, avx2 softmax"}}));
  for (const auto& [stage, seconds] : t.timings.stages()) CHECK(v["timings_s"][stage].get<double>() == Approx(seconds).margin(5e-7));
  CHECK(v["timings_s"]["total"].get<double>() == Approx(1.6));

  // A ridge heading has no geometric block; without the decoder there is no decoder block; a
  // self-pair shows only its flag and the timings.
  o.geometric = false;
  o.decoder = false;
  const auto ridge = nlohmann::json::parse(rasr::command_json(file, cmd, t, o));
  CHECK_FALSE(ridge.contains("geometric"));
  CHECK_FALSE(ridge.contains("decoder"));
  rasr::NavigationTrace self = t;
  self.calibration.self_pair = true;
  const auto s = nlohmann::json::parse(rasr::command_json(file, rasr::Command::same_view(), self, o));
  CHECK(s["self_pair"] == true);
  CHECK_FALSE(s.contains("candidates"));
  CHECK(s.contains("timings_s"));

  const auto e = nlohmann::json::parse(rasr::frame_error_json(file, "bad\nimage"));
  CHECK(e == nlohmann::json({{"current", file}, {"status", "failed"}, {"reasons", {"error"}}, {"error", "bad\nimage"}}));
}

TEST_CASE("image_files: image extensions in any case, no dot-files, no folders, by name") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_navigator_frames_list_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "sub.png");
  for (const char* f : {"b.JPG", "a.png", ".hidden.png", "notes.txt", "c.tiff", "d.webp", "e.jpeg.bak"}) touch(dir / f, "x");
  CHECK(rasr::image_files(dir) == std::vector<fs::path>{dir / "a.png", dir / "b.JPG", dir / "c.tiff", dir / "d.webp"});
  CHECK(rasr::is_image_file("x.PgM"));
  CHECK_FALSE(rasr::is_image_file("png"));
  CHECK(rasr::image_files(dir / "missing").empty());
}

TEST_CASE("watch_folder runs each new file once, when it holds still, until asked to stop") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_navigator_frames_watch_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  touch(dir / "old.png", "old");
  std::vector<fs::path> ran;
  int asks = 0;
  // The script runs in should_stop, which the watch asks between files and while idle.
  auto script = [&] {
    ++asks;
    if (asks == 3) {
      touch(dir / "b.png", "bb");
      touch(dir / "a.png", "");  // empty: not ready
    }
    if (asks == 400) touch(dir / "a.png", "now written");
    return ran.size() == 2 || asks > 5000;
  };
  const std::size_t frames =
      rasr::watch_folder(dir, {false, 10}, [&](const rasr::WatchedFrame& f) { ran.push_back(f.path); }, script);
  CHECK(frames == 2);
  CHECK(ran == std::vector<fs::path>{dir / "b.png", dir / "a.png"});  // old.png was there before

  // existing = true: what is there runs first, in name order.
  ran.clear();
  asks = 1000;
  const std::size_t again = rasr::watch_folder(dir, {true, 10}, [&](const rasr::WatchedFrame& f) { ran.push_back(f.path); },
                                               [&] { return ran.size() == 3 || ++asks > 5000; });
  CHECK(again == 3);
  CHECK(ran == std::vector<fs::path>{dir / "a.png", dir / "b.png", dir / "old.png"});
}

TEST_CASE("watch_folder latest: the newest complete frame, the older ones skipped and counted") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_navigator_frames_latest_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  touch(dir / "f0000.png", "there before");
  std::vector<rasr::WatchedFrame> ran;
  int asks = 0;
  auto script = [&] {
    ++asks;
    if (asks == 2)
      for (const char* f : {"f0001.png", "f0002.png", "f0003.png"}) touch(dir / f, "frame");
    if (asks == 200) {
      touch(dir / "f0004.png", "frame");
      touch(dir / "f0005.png", "frame");
      touch(dir / "f0000b.png", "older than the last frame taken: never taken");
    }
    return ran.size() == 2 || asks > 5000;
  };
  rasr::WatchOptions o;
  o.latest = true;
  o.poll_ms = 10;
  const double before = rasr::unix_now_seconds();
  CHECK(rasr::watch_folder(dir, o, [&](const rasr::WatchedFrame& f) { ran.push_back(f); }, script) == 2);
  REQUIRE(ran.size() == 2);
  CHECK(ran[0].path == dir / "f0003.png");
  CHECK(ran[0].skipped == 2);  // f0001 and f0002
  CHECK(ran[1].path == dir / "f0005.png");
  CHECK(ran[1].skipped == 1);  // f0004
  CHECK(ran[0].captured_unix_s >= before - 2.0);  // the files' mtimes, on the Unix clock
  CHECK(ran[0].captured_unix_s <= rasr::unix_now_seconds() + 1.0);

  // Without existing, nothing newer than what is there: nothing runs.
  asks = 4900;
  CHECK(rasr::watch_folder(dir, o, [&](const rasr::WatchedFrame& f) { ran.push_back(f); },
                           [&] { return ++asks > 5000; }) == 0);
  // existing: what is there counts too; the newest is taken once it holds still, the rest skipped.
  o.existing = true;
  ran.clear();
  asks = 1000;
  rasr::watch_folder(dir, o, [&](const rasr::WatchedFrame& f) { ran.push_back(f); },
                     [&] { return ran.size() == 1 || ++asks > 5000; });
  REQUIRE(ran.size() == 1);
  CHECK(ran[0].path == dir / "f0005.png");
  CHECK(ran[0].skipped == 6);
}

TEST_CASE("watch_folder: a frame that failed runs again once it changes; a vanished folder ends the watch") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_navigator_frames_retry_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<std::uintmax_t> sizes;  // the size each run saw
  int asks = 0;
  auto script = [&] {
    ++asks;
    if (asks == 2) touch(dir / "a.png", "half");
    // Long after the failed run: the writer finishes the frame.
    if (asks == 150) std::ofstream(dir / "a.png", std::ios::binary | std::ios::app) << " and the rest";
    return sizes.size() == 2 || asks > 3000;
  };
  const std::size_t frames = rasr::watch_folder(
      dir, {false, 10, false},
      [&](const rasr::WatchedFrame& f) {
        sizes.push_back(fs::file_size(f.path));
        return sizes.size() > 1;  // the first run fails (a half-written frame that does not decode)
      },
      script);
  CHECK(frames == 2);
  CHECK(sizes == std::vector<std::uintmax_t>{4, 17});
  CHECK(asks < 3000);

  // The folder goes away while watched: an IoError naming it, not a silent endless watch.
  asks = 0;
  try {
    rasr::watch_folder(dir, {false, 10, false}, [](const rasr::WatchedFrame&) {}, [&] {
      if (++asks == 5) fs::remove_all(dir);
      return asks > 3000;
    });
    FAIL("the watch went on without its folder");
  } catch (const rasr::IoError& e) {
    CHECK(e.path() == dir);
    CHECK_THAT(e.what(), Catch::Contains("the watched folder is gone"));
  }
  CHECK(asks < 3000);
  // A poll interval that would spin a core is refused before anything runs.
  CHECK_THROWS_AS(rasr::watch_folder(fs::temp_directory_path(), {false, 0, false}, [](const rasr::WatchedFrame&) {},
                                     [] { return false; }),
                  rasr::InvalidArgument);
}

// rasr::Navigator: configuration checks, input errors, trace contents, thread-safety.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>
#include <zip.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/backbone.hpp"
#include "rasr/heads_kernel.hpp"
#include "rasr/io/config.hpp"
#include "rasr/navigator/frames.hpp"
#include "rasr/navigator/opencv.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = RASR_TEST_DATA;

// The fixture model: small random-weight MASt3R, the four test heads as heads a..d, the
// bundled release calibration.
rasr::NavigatorConfig fixture_config() {
  rasr::NavigatorConfig c;
  c.backbone = kData / "mast3r" / "model.pth";
  c.heads = {kData / "heads" / "hierarchical.pt", kData / "heads" / "specialist.pt",
             kData / "heads" / "bucket_hybrid.pt", kData / "heads" / "public_mlp.pt"};
  c.image_size = 128;
  c.threads = 2;
  return c;
}

const rasr::Navigator& fixture_navigator() {
  static const rasr::Navigator nav(fixture_config());
  return nav;
}

fs::path scratch_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_navigator_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A copy of a head checkpoint whose pickled feature names have `from` replaced by `to` (same
// length, so the pickle stays valid).
fs::path patched_head(const fs::path& source, const std::string& from, const std::string& to, const fs::path& dir) {
  REQUIRE(from.size() == to.size());
  const fs::path target = dir / source.filename();
  fs::copy_file(source, target, fs::copy_options::overwrite_existing);
  int error = 0;
  zip_t* z = zip_open(target.string().c_str(), 0, &error);
  REQUIRE(z != nullptr);
  const zip_int64_t n = zip_get_num_entries(z, 0);
  bool patched = false;
  for (zip_int64_t i = 0; i < n; ++i) {
    const std::string name = zip_get_name(z, static_cast<zip_uint64_t>(i), 0);
    if (name.size() < 8 || name.substr(name.size() - 8) != "data.pkl") continue;
    zip_stat_t st;
    zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st);
    std::string bytes(st.size, '\0');
    zip_file_t* f = zip_fopen_index(z, static_cast<zip_uint64_t>(i), 0);
    REQUIRE(zip_fread(f, bytes.data(), st.size) == static_cast<zip_int64_t>(st.size));
    zip_fclose(f);
    const auto at = bytes.find(from);
    REQUIRE(at != std::string::npos);
    bytes.replace(at, from.size(), to);
    void* copy = std::malloc(bytes.size());
    std::memcpy(copy, bytes.data(), bytes.size());
    zip_source_t* src = zip_source_buffer(z, copy, bytes.size(), 1);
    REQUIRE(zip_file_replace(z, static_cast<zip_uint64_t>(i), src, 0) == 0);
    patched = true;
  }
  REQUIRE(patched);
  REQUIRE(zip_close(z) == 0);
  return target;
}

cv::Mat fixture_image(const char* name) {
  cv::Mat m = cv::imread((kData / "mast3r" / name).string(), cv::IMREAD_COLOR);
  REQUIRE_FALSE(m.empty());
  return m;
}

}  // namespace

TEST_CASE("navigator: missing or inconsistent model files are clear configuration errors", "[navigator]") {
  SECTION("missing backbone checkpoint") {
    auto c = fixture_config();
    c.backbone = kData / "mast3r" / "no_such_model.pth";
    CHECK_THROWS_AS(rasr::Navigator(c), rasr::ConfigError);
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("backbone checkpoint not found") &&
                                              Catch::Contains("no_such_model.pth"));
  }
  SECTION("no backbone given and none bundled") {
    auto c = fixture_config();
    c.backbone.clear();
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("no backbone checkpoint") && Catch::Contains("--backbone"));
  }
  SECTION("missing head checkpoint") {
    auto c = fixture_config();
    c.heads[2] = kData / "heads" / "distance_head_x.pt";
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("head checkpoint not found") &&
                                              Catch::Contains("distance_head_x.pt"));
  }
  SECTION("the bundled release has one head, the calibration needs four") {
    auto c = fixture_config();
    c.heads.clear();  // default: the heads of the release folder
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("expects 4 distance heads") &&
                                              Catch::Contains("got 1: distance_head_c.pt"));
  }
  SECTION("three heads for a four-column stacker") {
    auto c = fixture_config();
    c.heads.pop_back();
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("lastmeter_config.json") &&
                                              Catch::Contains("expects 4 distance heads") && Catch::Contains("got 3:"));
  }
  SECTION("a models folder that does not exist") {
    auto c = fixture_config();
    c.models_dir = kData / "no_such_models";
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("models directory not found"));
  }
  SECTION("a missing calibration config") {
    auto c = fixture_config();
    c.calibration = kData / "calibration" / "missing_config.json";
    CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("calibration config not found") &&
                                              Catch::Contains("missing_config.json"));
  }
}

TEST_CASE("navigator: heads whose feature names the descriptor does not produce", "[navigator]") {
  const fs::path dir = scratch_dir("features");
  auto c = fixture_config();
  // "pts3d_a_c0_mean" -> "pts3d_a_c0_MEAN": same length, a name no descriptor column has.
  c.heads[1] = patched_head(kData / "heads" / "specialist.pt", "pts3d_a_c0_mean", "pts3d_a_c0_MEAN", dir);
  CHECK_THROWS_AS(rasr::Navigator(c), rasr::ConfigError);
  CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("specialist.pt") && Catch::Contains("pts3d_a_c0_MEAN") &&
                                            Catch::Contains("descriptor"));

  // The same for a ridge heading model.
  auto h = fixture_config();
  nlohmann::json model = {{"model_type", "public_heading_ridge_sincos"},
                          {"feature_names", {"pts3d_a_c0_mean", "no_such_feature"}},
                          {"mean", {0.0, 0.0}},
                          {"std", {1.0, 1.0}},
                          {"sin_weights", {0.0, 0.0, 0.0}},
                          {"cos_weights", {0.0, 0.0, 1.0}}};
  const fs::path model_path = dir / "heading_ridge.json";
  std::ofstream(model_path) << model.dump();
  h.heading_model = model_path;
  CHECK_THROWS_WITH(rasr::Navigator(h), Catch::Contains("heading_ridge.json") && Catch::Contains("no_such_feature"));
}

TEST_CASE("navigator: unusable images are input errors, not crashes", "[navigator]") {
  const auto& nav = fixture_navigator();
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  cv::Mat float_image;
  a.convertTo(float_image, CV_32FC3, 1.0 / 255);
  CHECK_THROWS_AS(rasr::navigate(nav, float_image, b), rasr::InputError);
  CHECK_THROWS_WITH(rasr::navigate(nav, float_image, b), Catch::Contains("current image") && Catch::Contains("pixel type"));
  cv::Mat two_channels(240, 320, CV_8UC2, cv::Scalar(1, 2));
  CHECK_THROWS_WITH(rasr::navigate(nav, a, two_channels), Catch::Contains("goal image has 2 channels"));
  CHECK_THROWS_WITH(rasr::navigate(nav, cv::Mat(), b), Catch::Contains("current image is empty"));
  // Different aspect ratios give different network inputs: the pair cannot be batched.
  cv::Mat portrait;
  cv::rotate(b, portrait, cv::ROTATE_90_CLOCKWISE);
  CHECK_THROWS_WITH(rasr::navigate(nav, a, portrait), Catch::Contains("different sizes") && Catch::Contains("320x240"));
  // So elongated that the 128-pixel long side leaves less than one 16-pixel patch across.
  cv::Mat strip(4, 400, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat other_strip(4, 400, CV_8UC3, cv::Scalar(30, 20, 10));  // identical pixels would be same_view
  CHECK_THROWS_AS(rasr::navigate(nav, strip, other_strip), rasr::InputError);
  CHECK_THROWS_WITH(rasr::navigate(nav, a, strip), Catch::Contains("goal image (400x4) cannot be preprocessed"));
  // Small images are enlarged as the reference does (BICUBIC), not rejected.
  cv::Mat small;
  cv::resize(a, small, cv::Size(32, 24), 0, 0, cv::INTER_AREA);
  cv::Mat small_flipped;
  cv::flip(small, small_flipped, 1);
  CHECK(rasr::navigate(nav, small, small_flipped).status != rasr::CommandStatus::same_view);

  // Files: missing, and not an image.
  const fs::path dir = scratch_dir("images");
  CHECK_THROWS_WITH(nav.navigate(dir / "missing.png", kData / "mast3r" / "image_b.png"),
                    Catch::Contains("current image not found") && Catch::Contains("missing.png"));
  std::ofstream(dir / "text.png") << "not a png";
  CHECK_THROWS_WITH(nav.navigate(kData / "mast3r" / "image_a.png", dir / "text.png"),
                    Catch::Contains("could not be decoded") && Catch::Contains("text.png"));
}

TEST_CASE("navigator: a command, its trace and the self-pair rule", "[navigator]") {
  const auto& nav = fixture_navigator();
  CHECK(nav.head_names() == std::vector<std::string>{"hierarchical", "specialist", "bucket_hybrid", "public_mlp"});
  CHECK_THAT(nav.summary(), Catch::Contains("model.pth") && Catch::Contains("geometric"));

  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  rasr::NavigationTrace t;
  const rasr::Command cmd = rasr::navigate(nav, a, b, &t);
  REQUIRE(t.candidates.size() == 4);
  CHECK(t.input_size == std::array<int, 2>{96, 128});
  // The kernels that produced the figures, as the heads and the backbone name them.
  CHECK(t.heads_kernel == rasr::heads::kernel_report());
  CHECK(t.attention_kernel == rasr::backbone::attention_kernel(nav.backbone().config()));
  CHECK_FALSE(t.attention_kernel.empty());
  for (double c : t.candidates) CHECK(std::isfinite(c));
  // The command is what the calibration makes of the traced candidates and phi.
  const rasr::Command again = nav.calibration().command(rasr::Span<double>(t.candidates), t.phi);
  CHECK(cmd.heading_deg == again.heading_deg);
  CHECK(cmd.distance_m == again.distance_m);
  CHECK(cmd.heading_deg >= -180.0);
  CHECK(cmd.heading_deg < 180.0);
  CHECK(std::fmod(std::abs(cmd.distance_m), 2.5) == 0.0);  // the released 2.5 m grid
  CHECK(std::fmod(std::abs(cmd.heading_deg), 20.0) == 0.0);  // and 20 degree heading snap
  CHECK(t.phi == Approx(t.geometric.heading_deg).margin(5e-7));
  CHECK(t.timings.backbone > 0);
  CHECK(t.timings.total >= t.timings.backbone + t.timings.descriptor);

  // The same pair from files; and the batch form.
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  const rasr::Command from_files = nav.navigate(pa, pb);
  CHECK(from_files.heading_deg == cmd.heading_deg);
  CHECK(from_files.distance_m == cmd.distance_m);
  std::vector<rasr::NavigationTrace> traces;
  const auto batch = nav.navigate({{pa, pb}, {pb, pa}, {pa, pa}}, &traces);
  REQUIRE(batch.size() == 3);
  CHECK(batch[0].distance_m == cmd.distance_m);
  CHECK(traces[0].candidates == t.candidates);
  // Same image id on both sides: (0, 0) without running anything.
  CHECK(batch[2].heading_deg == 0.0);
  CHECK(batch[2].distance_m == 0.0);
  CHECK(traces[2].calibration.self_pair);
  CHECK(traces[2].timings.backbone == 0.0);
}

TEST_CASE("navigator: concurrent calls agree with sequential ones", "[navigator][threads]") {
  const auto& nav = fixture_navigator();
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  rasr::NavigationTrace expected_ab, expected_ba;
  rasr::navigate(nav, a, b, &expected_ab);
  rasr::navigate(nav, b, a, &expected_ba);
  std::vector<rasr::NavigationTrace> got(4);
  std::vector<std::thread> pool;
  for (int i = 0; i < 4; ++i) {
    pool.emplace_back([&, i] { rasr::navigate(nav, i % 2 ? b : a, i % 2 ? a : b, &got[static_cast<std::size_t>(i)]); });
  }
  for (auto& th : pool) th.join();
  for (int i = 0; i < 4; ++i) {
    const auto& e = i % 2 ? expected_ba : expected_ab;
    CHECK(got[static_cast<std::size_t>(i)].candidates == e.candidates);
    CHECK(got[static_cast<std::size_t>(i)].phi == e.phi);
  }
}

namespace {

// Everything of a trace that the backbone's bits reach, compared exactly.
void require_same_bits(const rasr::NavigationTrace& got, const rasr::NavigationTrace& expected) {
  REQUIRE(got.candidates.size() == expected.candidates.size());
  for (std::size_t i = 0; i < got.candidates.size(); ++i) CHECK(got.candidates[i] == expected.candidates[i]);
  CHECK(got.phi == expected.phi);
  CHECK(got.geometric.ab.yaw_deg == expected.geometric.ab.yaw_deg);
  CHECK(got.geometric.ba.yaw_deg == expected.geometric.ba.yaw_deg);
  CHECK(got.geometric.ab.inliers == expected.geometric.ab.inliers);
  CHECK(got.geometric.ba.inliers == expected.geometric.ba.inliers);
  CHECK(got.calibration.stacked == expected.calibration.stacked);
  CHECK(got.input_size == expected.input_size);
}

}  // namespace

TEST_CASE("navigator: a fixed goal gives the two-image call's bits, frame after frame", "[navigator][goal]") {
  rasr::NavigatorConfig config = fixture_config();
  config.file_pipeline_rounding = false;  // compare the unrounded candidates and phi
  rasr::Navigator nav(config);
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  cv::Mat mirrored;
  cv::flip(a, mirrored, 1);  // a third view of the same size
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";

  CHECK_FALSE(nav.has_goal());
  CHECK_THROWS_WITH(rasr::navigate(nav, a), Catch::Contains("no goal is set") && Catch::Contains("set_goal"));
  CHECK_THROWS_AS(nav.navigate(pa), rasr::InvalidArgument);

  rasr::NavigationTrace expected_a, expected_m;
  const rasr::Command cmd_a = rasr::navigate(nav, a, b, &expected_a);
  const rasr::Command cmd_m = rasr::navigate(nav, mirrored, b, &expected_m);
  REQUIRE(expected_a.candidates != expected_m.candidates);  // the frames really differ

  rasr::set_goal(nav, b);
  CHECK(nav.has_goal());
  for (const cv::Mat* frame : std::vector<const cv::Mat*>{&a, &mirrored, &a}) {
    rasr::NavigationTrace t;
    const rasr::Command cmd = rasr::navigate(nav, *frame, &t);
    const bool is_a = frame == &a;
    CHECK(cmd.heading_deg == (is_a ? cmd_a : cmd_m).heading_deg);
    CHECK(cmd.distance_m == (is_a ? cmd_a : cmd_m).distance_m);
    require_same_bits(t, is_a ? expected_a : expected_m);
    CHECK(t.timings.backbone > 0);
  }

  // Several threads on the const navigator with its goal set.
  std::vector<rasr::NavigationTrace> got(4);
  std::vector<std::thread> pool;
  for (int i = 0; i < 4; ++i)
    pool.emplace_back([&, i] { rasr::navigate(nav, i % 2 ? mirrored : a, &got[static_cast<std::size_t>(i)]); });
  for (auto& th : pool) th.join();
  for (int i = 0; i < 4; ++i) require_same_bits(got[static_cast<std::size_t>(i)], i % 2 ? expected_m : expected_a);

  // An unusable new goal is an error and keeps the previous one.
  CHECK_THROWS_AS(rasr::set_goal(nav, cv::Mat()), rasr::InputError);
  CHECK_THROWS_WITH(nav.set_goal(kData / "mast3r" / "missing.png"), Catch::Contains("missing.png"));
  rasr::NavigationTrace kept;
  rasr::navigate(nav, a, &kept);
  require_same_bits(kept, expected_a);

  // The path forms, with the self-pair rule against the goal's file name.
  nav.set_goal(pb);
  rasr::NavigationTrace from_file, self;
  const rasr::Command file_cmd = nav.navigate(pa, &from_file);
  CHECK(file_cmd.distance_m == cmd_a.distance_m);
  require_same_bits(from_file, expected_a);
  const rasr::Command self_cmd = nav.navigate(pb, &self);
  CHECK(self.calibration.self_pair);
  CHECK(self_cmd.distance_m == 0.0);
  CHECK(self.timings.backbone == 0.0);

  nav.clear_goal();
  CHECK_FALSE(nav.has_goal());
  CHECK_THROWS_AS(rasr::navigate(nav, a), rasr::InvalidArgument);
}

namespace {

// The pixels of `bgr` (cv::imread's order) in `format`, rows `stride` bytes apart (0: packed),
// with junk in the padding so a reader that ignores the stride sees it.
std::vector<std::uint8_t> pack(const cv::Mat& bgr, rasr::PixelFormat format, std::ptrdiff_t stride = 0) {
  const int ch = rasr::channel_count(format);
  if (stride == 0) stride = static_cast<std::ptrdiff_t>(bgr.cols) * ch;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(stride) * bgr.rows, 0xA5);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);  // B, G, R
      std::uint8_t* q = out.data() + y * stride + x * ch;
      switch (format) {
        case rasr::PixelFormat::rgb8: q[0] = p[2], q[1] = p[1], q[2] = p[0]; break;
        case rasr::PixelFormat::rgba8: q[0] = p[2], q[1] = p[1], q[2] = p[0], q[3] = 7; break;
        case rasr::PixelFormat::bgr8: q[0] = p[0], q[1] = p[1], q[2] = p[2]; break;
        case rasr::PixelFormat::bgra8: q[0] = p[0], q[1] = p[1], q[2] = p[2], q[3] = 200; break;
        case rasr::PixelFormat::mono8: q[0] = p[1]; break;
      }
    }
  }
  return out;
}

rasr::ImageView view_of(const std::vector<std::uint8_t>& buffer, const cv::Mat& like, rasr::PixelFormat format,
                        std::ptrdiff_t stride = 0) {
  return rasr::ImageView{buffer.data(), like.cols, like.rows, stride, format};
}

void require_same_command(const rasr::Command& got, const rasr::Command& expected) {
  CHECK(got.heading_deg == expected.heading_deg);
  CHECK(got.distance_m == expected.distance_m);
  CHECK(got.heading_continuous_deg == expected.heading_continuous_deg);
  CHECK(got.distance_continuous_m == expected.distance_continuous_m);
  CHECK(got.candidate_spread_m == expected.candidate_spread_m);
  CHECK(got.inlier_fraction == expected.inlier_fraction);
  CHECK(got.status == expected.status);
}

}  // namespace

TEST_CASE("navigator: set_goal prepares the goal's size, so the first navigate makes no preparation",
          "[navigator][goal]") {
  rasr::Navigator nav(fixture_config());
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  // The fixture's 4:3 views, then a 16:9 crop of them: another network size, prepared by its
  // own set_goal.
  const cv::Mat wide_a = a(cv::Rect(0, a.rows / 8, a.cols, a.cols * 9 / 16)).clone(),
                wide_b = b(cv::Rect(0, b.rows / 8, b.cols, b.cols * 9 / 16)).clone();
  std::array<int, 2> first_size{};
  for (const auto& [current, goal] : {std::pair<const cv::Mat*, const cv::Mat*>{&a, &b}, {&wide_a, &wide_b}}) {
    rasr::set_goal(nav, *goal);
    const std::size_t before = rasr::backbone::preparation_count();
    rasr::NavigationTrace t;
    (void)rasr::navigate(nav, *current, &t);
    INFO(t.input_size[0] << "x" << t.input_size[1]);
    CHECK(rasr::backbone::preparation_count() == before);
    if (current == &a) first_size = t.input_size;
    else CHECK(t.input_size != first_size);  // the second goal really is another size
  }
}

TEST_CASE("navigator: a single_size backbone serves the first goal's size; a goal of another size fails in set_goal",
          "[navigator][goal]") {
  rasr::NavigatorConfig config = fixture_config();
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  rasr::NavigationTrace want;
  const rasr::Command expected = rasr::navigate(*std::make_unique<rasr::Navigator>(config), a, b, &want);
  config.backbone_options.single_size = true;
  rasr::Navigator nav(config);
  CHECK(nav.config().backbone_options.single_size);
  rasr::set_goal(nav, b);
  rasr::NavigationTrace t;
  require_same_command(rasr::navigate(nav, a, &t), expected);
  require_same_bits(t, want);
  const cv::Mat wide_b = b(cv::Rect(0, b.rows / 8, b.cols, b.cols * 9 / 16)).clone();
  CHECK_THROWS_AS(rasr::set_goal(nav, wide_b), rasr::InvalidArgument);
  rasr::set_goal(nav, b);  // its own size again
  require_same_command(rasr::navigate(nav, a), expected);
}

TEST_CASE("navigator: ImageView rgb8, padded stride, rgba8, bgra8 and a BGR cv::Mat give the same bits",
          "[navigator][image_view]") {
  rasr::NavigatorConfig config = fixture_config();
  config.file_pipeline_rounding = false;
  rasr::Navigator nav(config);
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  rasr::NavigationTrace expected;
  const rasr::Command from_mat = rasr::navigate(nav, a, b, &expected);
  const auto b_rgb = pack(b, rasr::PixelFormat::rgb8);
  const rasr::ImageView goal = view_of(b_rgb, b, rasr::PixelFormat::rgb8);
  const std::ptrdiff_t padded = a.cols * 3 + 13;  // not a multiple of anything the pixels are
  for (auto [format, stride] : std::vector<std::pair<rasr::PixelFormat, std::ptrdiff_t>>{
           {rasr::PixelFormat::rgb8, 0},
           {rasr::PixelFormat::rgb8, padded},
           {rasr::PixelFormat::bgr8, 0},
           {rasr::PixelFormat::rgba8, a.cols * 4 + 8},
           {rasr::PixelFormat::bgra8, 0}}) {
    INFO(rasr::pixel_format_name(format) << ", stride " << stride);
    const auto buffer = pack(a, format, stride);
    rasr::NavigationTrace t;
    const rasr::Command cmd = nav.navigate(view_of(buffer, a, format, stride), goal, &t);
    require_same_command(cmd, from_mat);
    require_same_bits(t, expected);
  }
  // set_goal(view) + navigate(view) equals the two-image call.
  nav.set_goal(goal);
  const auto a_padded = pack(a, rasr::PixelFormat::rgb8, padded);
  rasr::NavigationTrace fixed;
  require_same_command(nav.navigate(view_of(a_padded, a, rasr::PixelFormat::rgb8, padded), &fixed), from_mat);
  require_same_bits(fixed, expected);

  // mono8 equals the grey cv::Mat.
  cv::Mat grey(a.rows, a.cols, CV_8UC1);
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) grey.at<std::uint8_t>(y, x) = a.at<cv::Vec3b>(y, x)[1];
  rasr::NavigationTrace grey_mat, grey_view;
  const rasr::Command g1 = rasr::navigate(nav, grey, b, &grey_mat);
  const auto mono = pack(a, rasr::PixelFormat::mono8);
  const rasr::Command g2 = nav.navigate(view_of(mono, a, rasr::PixelFormat::mono8), goal, &grey_view);
  require_same_command(g2, g1);
  require_same_bits(grey_view, grey_mat);

  // Bad views are input errors.
  CHECK_THROWS_WITH(nav.navigate(rasr::ImageView{}, goal), Catch::Contains("current image is empty"));
  CHECK_THROWS_WITH(nav.navigate(view_of(b_rgb, b, rasr::PixelFormat::rgb8, b.cols * 3 - 1), goal),
                    Catch::Contains("stride") && Catch::Contains("shorter than a row"));
  CHECK(rasr::parse_pixel_format("bgra8") == rasr::PixelFormat::bgra8);
  CHECK_FALSE(rasr::parse_pixel_format("yuv422").has_value());
}

TEST_CASE("navigator: same view by content, by name, or off", "[navigator][same_view]") {
  const fs::path dir = scratch_dir("same_view");
  fs::create_directories(dir / "flight");
  fs::create_directories(dir / "goal");
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  // A camera that restarted its numbering: two different pictures under one file name.
  fs::copy_file(pa, dir / "flight" / "frame_0001.png");
  fs::copy_file(pb, dir / "goal" / "frame_0001.png");
  // The goal's picture under another name.
  fs::copy_file(pb, dir / "flight" / "frame_0002.png");
  const fs::path same_name = dir / "flight" / "frame_0001.png", same_pixels = dir / "flight" / "frame_0002.png";
  const fs::path goal = dir / "goal" / "frame_0001.png";

  rasr::NavigationTrace reference;
  const rasr::Command expected = fixture_navigator().navigate(pa, pb, &reference);
  REQUIRE(expected.status != rasr::CommandStatus::same_view);

  SECTION("by_content, the default: pixels decide, names do not") {
    rasr::Navigator nav(fixture_config());
    CHECK(nav.config().same_view == rasr::SameView::by_content);
    rasr::NavigationTrace t;
    const rasr::Command cmd = nav.navigate(same_name, goal, &t);
    CHECK(cmd.status != rasr::CommandStatus::same_view);
    CHECK_FALSE(t.calibration.self_pair);
    CHECK(t.candidates == reference.candidates);
    require_same_command(cmd, expected);
    const rasr::Command same = nav.navigate(same_pixels, goal, &t);
    CHECK(same.status == rasr::CommandStatus::same_view);
    CHECK(same.heading_deg == 0.0);
    CHECK(same.distance_m == 0.0);
    CHECK(t.timings.backbone == 0.0);
    // The fixed goal: the same answers.
    nav.set_goal(goal);
    CHECK(nav.navigate(same_name).status != rasr::CommandStatus::same_view);
    CHECK(nav.navigate(same_name).distance_m == expected.distance_m);
    CHECK(nav.navigate(same_pixels).status == rasr::CommandStatus::same_view);
  }
  SECTION("by_name: the dataset's rule") {
    auto c = fixture_config();
    c.same_view = rasr::SameView::by_name;
    rasr::Navigator nav(c);
    CHECK(nav.navigate(same_name, goal).status == rasr::CommandStatus::same_view);
    const rasr::Command runs = nav.navigate(same_pixels, goal);
    CHECK(runs.status != rasr::CommandStatus::same_view);
    CHECK(runs.candidate_spread_m > 0.0);
    nav.set_goal(goal);
    CHECK(nav.navigate(same_name).status == rasr::CommandStatus::same_view);
    CHECK(nav.navigate(same_pixels).status != rasr::CommandStatus::same_view);
  }
  SECTION("off: always runs") {
    auto c = fixture_config();
    c.same_view = rasr::SameView::off;
    rasr::Navigator nav(c);
    rasr::NavigationTrace t;
    const rasr::Command cmd = nav.navigate(pb, pb, &t);
    CHECK(cmd.status != rasr::CommandStatus::same_view);
    CHECK(t.timings.backbone > 0.0);
  }
}

TEST_CASE("navigator: the command's status, continuous values, spread and inlier fraction", "[navigator][status]") {
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  rasr::NavigationTrace t;
  const rasr::Command cmd = fixture_navigator().navigate(pa, pb, &t);
  CHECK(cmd.replaced_values == 0);  // the fixture pair's descriptor is finite
  CHECK(cmd.candidate_spread_m == t.calibration.spread);
  CHECK(cmd.candidate_spread_m > 0.0);
  REQUIRE(cmd.inlier_fraction.has_value());
  const double fraction = *cmd.inlier_fraction;
  CHECK(fraction == static_cast<double>(t.geometric.ab.consistent + t.geometric.ba.consistent) /
                        static_cast<double>(t.geometric.ab.valid_points + t.geometric.ba.valid_points));
  CHECK(fraction > 0.0);
  CHECK(fraction <= 1.0);
  CHECK(cmd.status == (fraction < 0.5 ? rasr::CommandStatus::degraded : rasr::CommandStatus::ok));
  CHECK(cmd.reasons == (fraction < 0.5 ? std::vector<std::string>{"low_inliers"} : std::vector<std::string>{}));
  CHECK(std::isfinite(cmd.heading_continuous_deg));
  CHECK(std::abs(rasr::wrap180(cmd.heading_deg - cmd.heading_continuous_deg)) <= 10.0);  // 20-degree snap
  CHECK(std::abs(cmd.distance_m - cmd.distance_continuous_m) <= 1.25);                    // 2.5 m snap
  // Too few inliers for this navigator: degraded, with the same numbers.
  auto strict = fixture_config();
  strict.min_inlier_fraction = std::nextafter(fraction, 2.0);
  const rasr::Command degraded = rasr::Navigator(strict).navigate(pa, pb);
  CHECK(degraded.status == rasr::CommandStatus::degraded);
  CHECK(degraded.reasons == std::vector<std::string>{"low_inliers"});
  CHECK(degraded.distance_m == cmd.distance_m);
  strict.min_inlier_fraction = 1.5;
  CHECK_THROWS_WITH(rasr::Navigator(strict), Catch::Contains("min_inlier_fraction"));
}

TEST_CASE("navigator: the thread count is the navigator's, per call, not the process's", "[navigator][threads]") {
  const int before = rasr::backbone::threads();
  const int other = static_cast<int>(std::thread::hardware_concurrency()) + 1;  // differs from any default
  auto c = fixture_config();
  c.threads = 1;
  const rasr::Navigator one(c);
  CHECK(rasr::backbone::threads() == before);  // constructing it changed nothing
  one.navigate(kData / "mast3r" / "image_a.png", kData / "mast3r" / "image_b.png");
  CHECK(rasr::backbone::threads() == before);  // nor did a call
  {
    const rasr::backbone::ThreadScope scope(other);
    CHECK(rasr::backbone::threads() == other);
    int seen_elsewhere = 0;
    std::thread([&] { seen_elsewhere = rasr::backbone::threads(); }).join();
    CHECK(seen_elsewhere != other);  // another thread keeps its own count
  }
  CHECK(rasr::backbone::threads() == before);
  c.threads = -1;
  CHECK_THROWS_WITH(rasr::Navigator(c), Catch::Contains("threads must be >= 0"));
}

TEST_CASE("navigator: the library writes nothing to stdout or stderr", "[navigator][log]") {
  const fs::path capture = scratch_dir("quiet") / "stderr.txt";
  std::fflush(stdout);
  std::fflush(stderr);
  const int saved_err = ::dup(2), saved_out = ::dup(1);
  const int fd = ::open(capture.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  ::dup2(fd, 2);
  ::dup2(fd, 1);
  {
    rasr::Navigator nav(fixture_config());
    nav.set_goal(kData / "mast3r" / "image_b.png");
    nav.navigate(kData / "mast3r" / "image_a.png");
    try {
      nav.navigate(kData / "mast3r" / "missing.png");
    } catch (const rasr::Error&) {
    }
  }
  std::fflush(stdout);
  std::fflush(stderr);
  ::dup2(saved_err, 2);
  ::dup2(saved_out, 1);
  ::close(fd);
  ::close(saved_err);
  ::close(saved_out);
  std::ifstream in(capture);
  const std::string written{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  CHECK(written.empty());
}

TEST_CASE("navigate_frame: a watched frame gone before it is read is skipped with its reason, not failed",
          "[navigator][watch]") {
  rasr::Navigator nav(fixture_config());
  nav.set_goal(kData / "mast3r" / "image_b.png");
  const fs::path gone = scratch_dir("vanished") / "f0001.png";
  const rasr::WatchedFrame watched{gone, rasr::unix_now_seconds() - 0.25, 3};
  const rasr::FrameLine line = rasr::navigate_frame(nav, gone, false, &watched);
  CHECK(line.ok());
  CHECK(line.vanished);
  const auto j = nlohmann::json::parse(line.json);
  CHECK(j["current"] == gone.string());
  CHECK(j["vanished"] == "the file was removed before it could be read");
  CHECK(j["status"] == "skipped");  // every line has a status
  CHECK_FALSE(j.contains("error"));
  CHECK(j["captured_unix_s"].get<double>() == Approx(watched.captured_unix_s).margin(1e-6));
  CHECK(j["latency_s"].get<double>() >= 0.25);
  CHECK(j["latency_s"].get<double>() < 60.0);  // from the capture the watch saw, not from time zero
  CHECK(j["skipped"] == 3);

  // A file given by name (not watched) that is missing, or a watched one that does not decode:
  // failures, with the error.
  const rasr::FrameLine plain = rasr::navigate_frame(nav, gone);
  CHECK_FALSE(plain.ok());
  CHECK_FALSE(plain.vanished);
  std::ofstream(gone, std::ios::binary) << "not an image";
  const rasr::FrameLine broken = rasr::navigate_frame(nav, gone, false, &watched);
  CHECK_FALSE(broken.ok());
  CHECK_FALSE(broken.vanished);
  CHECK(nlohmann::json::parse(broken.json).contains("error"));
}

TEST_CASE("navigator: bad frames are failed statuses in the controller forms, with a reason", "[navigator][failed]") {
  const auto& nav = fixture_navigator();
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  const fs::path dir = scratch_dir("failed");
  std::ofstream(dir / "text.png") << "not a png";
  const rasr::CallOptions call;
  auto failed = [](const rasr::Command& c, const std::string& reason, const std::string& text) {
    CHECK(c.status == rasr::CommandStatus::failed);
    CHECK(c.reasons == std::vector<std::string>{reason});
    CHECK_THAT(c.message, Catch::Contains(text));
    CHECK_FALSE(c.arrived);
    CHECK_FALSE(c.has_motion());
  };
  failed(nav.navigate(dir / "missing.png", pb, call), "image_not_found", "missing.png");
  failed(nav.navigate(pa, dir / "text.png", call), "undecodable_image", "text.png");
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  cv::Mat portrait;
  cv::rotate(b, portrait, cv::ROTATE_90_CLOCKWISE);
  const auto pa_view = rasr::image_view(a), portrait_view = rasr::image_view(portrait);
  failed(nav.navigate(pa_view, portrait_view, call), "aspect_ratio", "different sizes");
  failed(nav.navigate(rasr::ImageView{}, rasr::image_view(b), call), "bad_image", "current image is empty");
  // The throwing form still throws, with the same message.
  CHECK_THROWS_AS(nav.navigate(pa_view, portrait_view), rasr::InputError);

  // A fixed goal: a stream with an undecodable frame in the middle goes on after it.
  rasr::Navigator stream(fixture_config());
  stream.set_goal(pb);
  const rasr::Command before = stream.navigate(pa, call);
  const rasr::Command bad = stream.navigate(dir / "text.png", call);
  const rasr::Command after = stream.navigate(pa, call);
  CHECK(before.has_motion());
  failed(bad, "undecodable_image", "text.png");
  require_same_command(after, before);
  // The same through navigate_frame (rasr-run's lines): every line has a status.
  const auto ok_line = nlohmann::json::parse(rasr::navigate_frame(stream, pa).json);
  const rasr::FrameLine bad_line = rasr::navigate_frame(stream, dir / "text.png");
  CHECK_FALSE(bad_line.ok());
  const auto bad_json = nlohmann::json::parse(bad_line.json);
  CHECK(bad_json["status"] == "failed");
  CHECK(bad_json["reasons"] == nlohmann::json::array({"undecodable_image"}));
  CHECK(ok_line.contains("status"));
  CHECK(ok_line["distance_interval_m"].is_null());  // the release calibration has no intervals
  // A misuse still throws: no goal.
  rasr::Navigator no_goal(fixture_config());
  CHECK_THROWS_AS(no_goal.navigate(pa, call), rasr::InvalidArgument);
}

TEST_CASE("navigator: the aspect policy crops or letterboxes a view of another aspect ratio", "[navigator][aspect]") {
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  cv::Mat wide;
  cv::resize(a, wide, cv::Size(a.cols * 3 / 2, a.rows), 0, 0, cv::INTER_LINEAR);
  for (auto policy : {rasr::AspectPolicy::crop, rasr::AspectPolicy::letterbox}) {
    auto c = fixture_config();
    c.aspect = policy;
    rasr::Navigator nav(c);
    rasr::NavigationTrace t;
    const rasr::Command cmd = nav.navigate(rasr::image_view(wide), rasr::image_view(b), rasr::CallOptions{}, &t);
    CHECK(cmd.has_motion());
    rasr::NavigationTrace same;
    nav.navigate(rasr::image_view(a), rasr::image_view(b), rasr::CallOptions{}, &same);
    CHECK(t.input_size == same.input_size);  // adapted to the goal's network input
    // A view of the goal's aspect ratio is untouched: the policy does not change its bits.
    require_same_command(nav.navigate(rasr::image_view(a), rasr::image_view(b)),
                         fixture_navigator().navigate(rasr::image_view(a), rasr::image_view(b)));
  }
  auto refuse = fixture_config();
  rasr::Navigator nav(refuse);
  CHECK(nav.navigate(rasr::image_view(wide), rasr::image_view(b), rasr::CallOptions{}).reasons ==
        std::vector<std::string>{"aspect_ratio"});
}

TEST_CASE("navigator: a stopped call returns cancelled; the backbone checks between blocks", "[navigator][cancel]") {
  const auto& nav = fixture_navigator();
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  rasr::StopSource source;
  rasr::CallOptions call;
  call.stop = source.token();
  CHECK(nav.navigate(pa, pb, call).status != rasr::CommandStatus::cancelled);
  CHECK(source.request_stop());
  CHECK_FALSE(source.request_stop());
  rasr::NavigationTrace t;
  const rasr::Command stopped = nav.navigate(pa, pb, call, &t);
  CHECK(stopped.status == rasr::CommandStatus::cancelled);
  CHECK_FALSE(stopped.has_motion());
  CHECK(t.candidates.empty());
  rasr::CallOptions late;
  late.deadline = std::chrono::steady_clock::now() - std::chrono::milliseconds(1);
  CHECK(nav.navigate(pa, pb, late).status == rasr::CommandStatus::cancelled);

  // Between blocks: a check that says stop at its last question stops the encoder before its
  // last block, after the others ran.
  const auto& model = nav.backbone();
  const int depth = model.config().enc_depth;
  REQUIRE(depth >= 2);
  xt::xtensor<float, 4> image = xt::zeros<float>({std::size_t{1}, std::size_t{3}, std::size_t{64}, std::size_t{64}});
  int asked = 0;
  {
    const rasr::backbone::StopScope scope([&] { return ++asked >= depth; });
    CHECK_THROWS_AS(model.encode(image), rasr::backbone::Cancelled);
  }
  CHECK(asked == depth);
  // Without a scope nothing is asked, and the encoder runs.
  CHECK_FALSE(model.encode(image).empty());
  CHECK(asked == depth);
  // The decoder asks too: once per layer and before each head.
  const auto encoded = model.encode(image);
  asked = 0;
  {
    const rasr::backbone::StopScope scope([&] { return ++asked > model.config().dec_depth; });
    CHECK_THROWS_AS(model.decode(encoded, encoded), rasr::backbone::Cancelled);
  }
  CHECK(asked == model.config().dec_depth + 1);
}

TEST_CASE("navigator: set_goal racing navigate: each call finishes on the goal it started with", "[navigator][race]") {
  // Runs under ThreadSanitizer in scripts/test.sh (build-tsan).
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  const cv::Mat a = fixture_image("image_a.png"), b = fixture_image("image_b.png");
  cv::Mat mirrored;
  cv::flip(b, mirrored, 1);
  auto c = fixture_config();
  c.threads = 1;
  rasr::Navigator nav(c);
  const rasr::Command to_b = nav.navigate(rasr::image_view(a), rasr::image_view(b));
  const rasr::Command to_m = nav.navigate(rasr::image_view(a), rasr::image_view(mirrored));
  REQUIRE(to_b.distance_continuous_m != to_m.distance_continuous_m);
  nav.set_goal(rasr::image_view(b));
  std::atomic<bool> done{false};
  std::atomic<int> switches{0};
  std::thread setter([&] {
    for (int i = 0; !done.load(); ++i) {
      nav.set_goal(rasr::image_view(i % 2 ? b : mirrored));
      if (i % 3 == 0) CHECK(nav.has_goal());
      ++switches;
    }
  });
  std::vector<rasr::Command> got(6);
  std::vector<std::thread> callers;
  for (int k = 0; k < 2; ++k) {
    callers.emplace_back([&, k] {
      for (int i = 0; i < 3; ++i) got[static_cast<std::size_t>(3 * k + i)] = nav.navigate(rasr::image_view(a), rasr::CallOptions{});
    });
  }
  for (auto& t : callers) t.join();
  done = true;
  setter.join();
  CHECK(switches.load() > 0);
  for (const rasr::Command& cmd : got) {
    // One goal or the other, never a mixture.
    const bool is_b = cmd.distance_continuous_m == to_b.distance_continuous_m;
    require_same_command(cmd, is_b ? to_b : to_m);
  }
  nav.clear_goal();
  CHECK_FALSE(nav.has_goal());
}

TEST_CASE("navigator: a calibration with intervals gives both intervals, the same numbers, arrival and wide_interval",
          "[navigator][intervals]") {
  const fs::path dir = scratch_dir("intervals");
  nlohmann::json config = rasr::io::read_json_file(rasr::io::release_dir() / "lastmeter_config.json");
  config["intervals"] = {{"method", "split_conformal"},
                         {"coverage", 0.9},
                         {"min_rows", 50},
                         {"global", {{"distance_m", {-3.0, 4.0}}, {"heading_deg", {-30.0, 25.0}}, {"rows", 500}}},
                         {"buckets", nlohmann::json::array()},
                         {"regimes", nlohmann::json::array()}};
  std::ofstream(dir / "lastmeter_config.json") << config.dump();
  auto c = fixture_config();
  c.calibration = dir / "lastmeter_config.json";
  rasr::Navigator nav(c);
  const fs::path pa = kData / "mast3r" / "image_a.png", pb = kData / "mast3r" / "image_b.png";
  const rasr::Command plain = fixture_navigator().navigate(pa, pb);
  const rasr::Command cmd = nav.navigate(pa, pb);
  require_same_command(cmd, plain);  // the intervals change no number
  CHECK_FALSE(plain.distance_interval_m.has_value());
  REQUIRE(cmd.distance_interval_m.has_value());
  REQUIRE(cmd.heading_interval_deg.has_value());
  CHECK(cmd.distance_interval_m->lo == cmd.distance_continuous_m - 3.0);
  CHECK(cmd.distance_interval_m->hi == cmd.distance_continuous_m + 4.0);
  CHECK(cmd.heading_interval_deg->lo == cmd.heading_continuous_deg - 30.0);
  CHECK(cmd.heading_interval_deg->hi == cmd.heading_continuous_deg + 25.0);
  // Arrival: the field follows the configured rule.
  CHECK(cmd.arrived == nav.config().arrival(cmd));
  auto generous = c;
  generous.arrival.max_distance_m = 1e6;
  generous.arrival.require_interval_covers_zero = false;
  generous.arrival.allow_degraded = true;
  CHECK(rasr::Navigator(generous).navigate(pa, pb).arrived);
  // Wider than allowed: degraded, reason wide_interval, same numbers.
  auto narrow = c;
  narrow.max_interval_width_m = 6.5;
  const rasr::Command wide = rasr::Navigator(narrow).navigate(pa, pb);
  CHECK(wide.status == rasr::CommandStatus::degraded);
  CHECK(wide.reasons.back() == "wide_interval");
  CHECK(wide.distance_m == cmd.distance_m);
  narrow.max_interval_width_m = -1;
  CHECK_THROWS_AS(rasr::Navigator(narrow), rasr::ConfigError);
}

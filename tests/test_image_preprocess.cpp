// Preprocessing against the reference: the fixture images reproduce the reference model inputs,
// the resampler reproduces Pillow's output, the geometry follows DUSt3R's load_images.
#include <catch2/catch.hpp>

#include "address_space_cap.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/image/preprocess.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::image::Filter;
using rasr::image::RgbImage;

namespace {

const fs::path kData = RASR_TEST_DATA;

// The 13x7 test pattern of the Pillow references below.
RgbImage pattern() {
  RgbImage im(13, 7);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 13; ++x)
      for (int c = 0; c < 3; ++c)
        im.row(y)[3 * x + c] = static_cast<std::uint8_t>((x * 37 + y * 91 + c * 53 + x * y * 5) % 256);
  return im;
}

struct PillowReference {
  const char* name;
  int width, height;
  Filter filter;
  std::string hex;  // np.asarray(Image.fromarray(pattern).resize((w, h), filter)).tobytes().hex()
};

// Generated with Pillow 9.4 (Debian bookworm's python3-pil):
//   im = Image.fromarray(pattern); im.resize((w, h), Image.BICUBIC or Image.LANCZOS)
const PillowReference kPillow[] = {
  {"bicubic_20x11", 20, 11, Filter::bicubic,
   "002c61073c7023588f3b6fb4528fd06bb2e790caffadedb7c4f519f04d2aa5024b002e630545872962a64087"
   "bd57a0e773b7bc98cf09b7eb00c6fb1e2052952f6bae4e91ba71b17b949177a05f986379b7589c9b7aad5a9e"
   "6670814f923272a94b9472718959894c7baa599ea6789567914a73b6548bcf6d6197bc75a3dd92badaa3e63b"
   "c78b19cb0947312663014a7d3065944b7caf6b96d48cb2ea9ee05fb3b012d0163ffd195bdb42753d5e8d3a74"
   "ac5b7fbfadf03fcd9756d0366f4f5d5b3a60726157a04e81cd60b0928ec024ac4b3dd31d64ef4b807e6c7f41"
   "7c896e77a99c90d6b3b5c09ed844b77748cf1e687fc02a9f7545a928733c53a631889d67a9809a84ad988e80"
   "76aa21944444bd2371d7598f817e7b58867a856e9f6886d35fb0c992dd5cc08f66db45860d4277255a8f4c81"
   "b76da2e98fd191b2da13e543369c175f134b802f6da25a8fcd7cb1e99ee560c6b917e9224a6b2b6d135a8f45"
   "7cb16da2d785baef3b70d15da28994c340cb596f975268447a526f57836f65bc549eda83d77ab8ba5cd7588b"
   "83777d5d8c868e78af83a25c869b29b4325f6a47962270b88cbfc086c66b8bac14bf334480277c1f63a74a9a"
   "9d82abb9b0a5d7a9d86bbfb547e4487a7f65824e879a838bc48cbb67a2b02cd63a607f49652a6f5ed5ff3471"
   "a748073b6d375d9d5b8ad57bbae4aaf456e1b433fa356d7257914086bf7aa9e19fe463cbc023f5335d804381"
   "3477ab739adb9ac770ade30c6f9f58508485376ea964af649f986fc3649881986c839478b16fa388a06f8c9d"
   "6cbb699d8b957880a074b574a79f9c7d6bab692e709f528e877fb36810468d386dbc75acc7a0e828da910feb"
   "1250503e8a2878c669b0e1a1f04edeb816ff255676408e307cc86eb6f4baf775aade1e0a3f5a154a994479c1"
  },
  {"lanczos_5x3", 5, 3, Filter::lanczos,
   "657e8e76848c7970767e6e8a9398727c837874767a8f818693817c82788b668e758c85869c9786948b81678a"
   "76"
  },
  {"bicubic_6x7", 6, 7, Filter::bicubic,
   "174c8164a1d8bcaf6e423569508db8a5da2f7cb7bfa1654129559b85baa0d742425967a2b4743e4069a9a496"
   "55b5316661a8cacc9656326da8a7a76b5f467983b69d915555548fca9ca5666a466f83beb2b2736e7ca18488"
   "49525a8f5f6ea5adbc7c6a82ab99a468707cb686538e96ac7053749c98b06f6b7db4973c7179"
  },
  {"lanczos_13x4", 13, 4, Filter::lanczos,
   "3368915883b675a8649a56a04892c483b654a84679416a9f5c9160835287bd79ac6b9e3b90bb6073a85cb157"
   "93518e83887d5a7754984f92498d447cce77ac71a655a05085867fb876b269ad52a764999a619d43a1469c4a"
   "9f7ca38079837cb580b86fb473a877ac5baf5f9454974ead528a55928776ab653e719c7da84db459a365af6b"
   "bb77aa83b654c560956ca170ad7cb18abd5a3b669972a561"
  },
};

std::vector<std::uint8_t> from_hex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    out.push_back(static_cast<std::uint8_t>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

fs::path temp_dir() {
  fs::path dir = fs::temp_directory_path() / ("rasr_test_image_preprocess_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

}  // namespace

TEST_CASE("preprocessing reproduces the reference inputs of the fixture images", "[preprocess]") {
  for (const std::string name : {"image_a", "image_b"}) {
    const xt::xtensor<float, 4> got = rasr::image::load_image(kData / "mast3r" / (name + ".png"), {128});
    const xt::xtensor<float, 4> expected = rasr::formats::read_npy_float(kData / "mast3r" / (name + ".input.npy"));
    INFO(name);
    REQUIRE(got.shape() == expected.shape());
    double worst = 0, total = 0;
    std::size_t exact = 0;
    for (std::size_t i = 0; i < got.size(); ++i) {
      const double d = std::abs(static_cast<double>(got.data()[i]) - expected.data()[i]);
      worst = std::max(worst, d);
      total += d;
      exact += d == 0 ? 1 : 0;
    }
    CHECK(worst <= 2.0 / 255);
    CHECK(total / got.size() <= 0.5 / 255);
    // The resampler is Pillow's arithmetic, so in fact every value is identical.
    CHECK(exact == got.size());
  }
}

TEST_CASE("resize reproduces Pillow's LANCZOS and BICUBIC", "[preprocess]") {
  const RgbImage src = pattern();
  for (const auto& ref : kPillow) {
    INFO(ref.name);
    const RgbImage out = rasr::image::resize(src, ref.width, ref.height, ref.filter);
    REQUIRE(out.width == ref.width);
    REQUIRE(out.height == ref.height);
    const std::vector<std::uint8_t> expected = from_hex(ref.hex);
    REQUIRE(expected.size() == out.pixels.size());
    std::size_t different = 0;
    for (std::size_t i = 0; i < expected.size(); ++i) different += out.pixels[i] != expected[i];
    CHECK(different == 0);
  }
  // Same size: a copy, no resampling.
  CHECK(rasr::image::resize(src, 13, 7, Filter::lanczos).pixels == src.pixels);
  // A flat image stays flat through the clipping and fixed-point rounding.
  RgbImage flat(9, 5);
  std::fill(flat.pixels.begin(), flat.pixels.end(), 200);
  for (Filter f : {Filter::lanczos, Filter::bicubic}) {
    const RgbImage up = rasr::image::resize(flat, 31, 17, f), down = rasr::image::resize(flat, 4, 2, f);
    CHECK(std::all_of(up.pixels.begin(), up.pixels.end(), [](auto v) { return v == 200; }));
    CHECK(std::all_of(down.pixels.begin(), down.pixels.end(), [](auto v) { return v == 200; }));
  }
  CHECK_THROWS_AS(rasr::image::resize(src, 0, 4, Filter::bicubic), rasr::InvalidArgument);
}

TEST_CASE("geometry follows the reference: long side, patch-multiple centre crop, 4:3 squares",
          "[preprocess]") {
  using rasr::image::plan;
  auto g = plan(640, 480, {512});  // shrink, already a multiple of 16
  CHECK(g.filter == Filter::lanczos);
  CHECK(g.resized_width == 512);
  CHECK(g.resized_height == 384);
  CHECK((g.left == 0 && g.top == 0 && g.right == 512 && g.bottom == 384));
  g = plan(300, 200, {512});  // enlarge: BICUBIC, 512x341 cropped to 512x336
  CHECK(g.filter == Filter::bicubic);
  CHECK(g.resized_height == 341);
  CHECK((g.left == 0 && g.top == 2 && g.right == 512 && g.bottom == 338));
  g = plan(1000, 1000, {512});  // square: cropped to 4:3
  CHECK((g.width() == 512 && g.height() == 384 && g.top == 64));
  g = plan(1000, 1000, {512, 16, true});
  CHECK(g.height() == 512);
  g = plan(300, 225, {128});  // 225 * 128 / 300 = 96 exactly
  CHECK((g.resized_width == 128 && g.resized_height == 96));
  g = plan(512, 384, {512});  // already the working size: no resampling
  CHECK(!g.resize);
  g = plan(1001, 333, {512});  // 333 * 512 / 1001 = 170.33 -> 170, crop 160
  CHECK((g.resized_height == 170 && g.height() == 160 && g.top == 5));
  g = plan(8, 5, {4, 1});  // 5 * 4 / 8 = 2.5: Python's round() goes to even
  CHECK(g.resized_height == 2);
  g = plan(8, 7, {4, 1});  // 3.5 -> 4
  CHECK(g.resized_height == 4);
  CHECK_THROWS_WITH(plan(10, 200, {128}), Catch::Contains("10x200") && Catch::Contains("patch"));
  CHECK_THROWS_AS(plan(0, 10), rasr::InvalidArgument);
}

TEST_CASE("normalisation maps 0..255 to [-1, 1] in float32, channels first", "[preprocess]") {
  RgbImage im(2, 1);
  im.pixels = {0, 128, 255, 10, 20, 30};
  const xt::xtensor<float, 4> x = rasr::image::normalize(im);
  REQUIRE(x.shape() == std::array<std::size_t, 4>{1, 3, 1, 2});
  CHECK(x(0, 0, 0, 0) == -1.0f);
  CHECK(x(0, 2, 0, 0) == 1.0f);
  CHECK(x(0, 1, 0, 0) == (128.0f / 255.0f - 0.5f) / 0.5f);
  CHECK(x(0, 0, 0, 1) == (10.0f / 255.0f - 0.5f) / 0.5f);
  CHECK(x(0, 2, 0, 1) == (30.0f / 255.0f - 0.5f) / 0.5f);
}

TEST_CASE("unreadable images fail with the file's name", "[preprocess]") {
  const fs::path dir = temp_dir();
  const fs::path missing = dir / "missing.png";
  CHECK_THROWS_WITH(rasr::image::read_rgb(missing),
                    Catch::Contains(missing.string()) && Catch::Contains("does not exist"));
  const fs::path corrupt = dir / "corrupt.jpg";
  std::ofstream(corrupt) << "this is not a JPEG";
  CHECK_THROWS_AS(rasr::image::read_rgb(corrupt), rasr::InputError);
  CHECK_THROWS_WITH(rasr::image::read_rgb(corrupt), Catch::Contains(corrupt.string()));
  // A real image decodes as RGB (OpenCV reads BGR).
  const RgbImage a = rasr::image::read_rgb(kData / "mast3r" / "image_a.png");
  CHECK((a.width == 320 && a.height == 240));
  fs::remove_all(dir);
}

#ifndef RASR_TEST_ASAN
TEST_CASE("an allocation failure leaves as a rasr::DependencyError naming the function and the file",
          "[preprocess]") {
  const RgbImage small = pattern();
  const fs::path png = kData / "mast3r" / "image_a.png";
  rasr::image::PreprocessOptions huge;
  huge.size = 40000;  // a 40000-pixel long side: gigabytes
  std::string resized, loaded;
  {
    const rasr_test::AddressSpaceCap cap(256u << 20);
    if (!cap.ok() && rasr_test::AddressSpaceCap::emulated()) {
      WARN("the address-space cap is not in force under this emulator: no allocation failure to test");
      return;
    }
    REQUIRE(cap.ok());
    try {
      rasr::image::resize(small, 30000, 20000, Filter::bicubic);
    } catch (const rasr::Error& e) {
      resized = std::string(rasr::class_name(e.kind())) + ": " + e.what();
    }
    try {
      rasr::image::load_image(png, huge);
    } catch (const rasr::Error& e) {
      loaded = std::string(rasr::class_name(e.kind())) + ": " + e.what();
    }
  }
  CHECK(resized == "DependencyError: image::resize: 13x7 to 30000x20000: out of memory (std::bad_alloc)");
  CHECK_THAT(loaded, Catch::StartsWith("DependencyError: " + png.string() + ": image::resize: ") &&
                         Catch::EndsWith(": out of memory (std::bad_alloc)"));
  // Uncapped, resizing works: the failure was the allocation's.
  CHECK(rasr::image::resize(small, 300, 200, Filter::bicubic).width == 300);
}
#endif

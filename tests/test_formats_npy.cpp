#include <catch2/catch.hpp>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <xtensor/xadapt.hpp>
#include <xtensor/xarray.hpp>
#include <xtensor/xmanipulation.hpp>
#include <xtensor/xtensor.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/npy.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

using Shape = std::vector<std::size_t>;
template <class A>
Shape shape_of(const A& a) {
  return Shape(a.shape().begin(), a.shape().end());
}

fs::path temp_dir() {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_npy_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

void write_raw(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

// A hand-made .npy: header dict text and raw body bytes.
std::string npy_file(const std::string& dict, const std::string& body, int version = 1) {
  std::string header = dict;
  const std::size_t prefix = version == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(version);
  out += '\0';
  const std::uint32_t n = static_cast<std::uint32_t>(header.size());
  out += static_cast<char>(n & 0xff);
  out += static_cast<char>((n >> 8) & 0xff);
  if (version != 1) {
    out += static_cast<char>((n >> 16) & 0xff);
    out += static_cast<char>((n >> 24) & 0xff);
  }
  return out + header + body;
}

template <class T>
std::string bytes_of(std::initializer_list<T> values) {
  std::string out;
  for (T v : values) out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  return out;
}

}  // namespace

TEST_CASE("npy: reads the reference fixtures") {
  const fs::path dir = fs::path(RASR_TEST_DATA) / "mast3r";
  const xt::xarray<float> input = rasr::formats::read_npy_float(dir / "image_a.input.npy");
  REQUIRE(shape_of(input) == Shape{1, 3, 96, 128});
  // Preprocessed pixels lie in [-1, 1] and are multiples of 1/127.5 offsets from -1.
  for (float v : input) {
    REQUIRE(v >= -1.0f);
    REQUIRE(v <= 1.0f);
    const double level = (static_cast<double>(v) + 1.0) * 127.5;
    REQUIRE(std::abs(level - std::round(level)) < 1e-3);
  }
  const xt::xarray<float> desc = rasr::formats::read_npy_float(dir / "pred1_desc.npy");
  REQUIRE(shape_of(desc) == Shape{2, 96, 128, 24});
  // Descriptors are L2-normalised per pixel.
  for (std::size_t p = 0; p < 10; ++p) {
    double sq = 0;
    for (std::size_t c = 0; c < 24; ++c) sq += double(desc.data()[p * 24 + c]) * desc.data()[p * 24 + c];
    REQUIRE(std::sqrt(sq) == Approx(1.0).epsilon(1e-5));
  }
}

TEST_CASE("npy: write and read back every supported type") {
  const fs::path dir = temp_dir();
  const xt::xtensor<float, 2> f = {{1.5f, -2.0f, NAN}, {INFINITY, 0.0f, 1e-30f}};
  rasr::formats::write_npy(dir / "f.npy", f);
  const auto f2 = rasr::formats::read_npy_float(dir / "f.npy");
  REQUIRE(shape_of(f2) == shape_of(f));
  REQUIRE(std::memcmp(f2.data(), f.data(), f.size() * 4) == 0);
  // float32 widens exactly to double.
  const auto fd = rasr::formats::read_npy_double(dir / "f.npy");
  REQUIRE(fd(0, 0) == 1.5);
  REQUIRE(std::isnan(fd(0, 2)));

  const xt::xarray<double> d = {0.1, -1e300, 3.0};
  rasr::formats::write_npy(dir / "d.npy", d);
  const auto d2 = rasr::formats::read_npy_double(dir / "d.npy");
  REQUIRE(shape_of(d2) == Shape{3});
  REQUIRE((d2 == d));
  REQUIRE((rasr::formats::read_npy_float(dir / "d.npy")(0) == 0.1f));

  const xt::xarray<std::int64_t> i = {{1, -2}, {1LL << 40, 0}};
  rasr::formats::write_npy(dir / "i.npy", i);
  REQUIRE((rasr::formats::read_npy_int64(dir / "i.npy") == i));

  const xt::xarray<std::uint8_t> b = {1, 0, 7, 0};
  rasr::formats::write_npy_bool(dir / "b.npy", b);
  REQUIRE((rasr::formats::read_npy_bool(dir / "b.npy") == xt::xarray<std::uint8_t>{1, 0, 1, 0}));
  REQUIRE(rasr::formats::read_npy(dir / "b.npy").type == rasr::formats::DType::boolean);
  rasr::formats::write_npy(dir / "u8.npy", b);  // uint8 stays uint8
  REQUIRE(rasr::formats::read_npy(dir / "u8.npy").type == rasr::formats::DType::uint8);

  // 0-d and empty arrays.
  const xt::xarray<float> scalar = 4.0f;
  rasr::formats::write_npy(dir / "s.npy", scalar);
  const auto s2 = rasr::formats::read_npy_float(dir / "s.npy");
  REQUIRE(s2.dimension() == 0);
  REQUIRE(s2() == 4.0f);
  const auto empty = xt::xarray<float>::from_shape({0, 5});
  rasr::formats::write_npy(dir / "e.npy", empty);
  REQUIRE(shape_of(rasr::formats::read_npy_float(dir / "e.npy")) == Shape{0, 5});

  // The header is NumPy's: 64-byte aligned, version 1.0, C order.
  const std::string bytes = rasr::formats::npy_bytes(f);
  REQUIRE(bytes.substr(0, 8) == std::string("\x93NUMPY\x01\x00", 8));
  const std::size_t header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  REQUIRE((10 + header_len) % 64 == 0);
  REQUIRE(bytes.find("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }") == 10);
  fs::remove_all(dir);
}

TEST_CASE("npy: converts Fortran order, big-endian and version 2 files") {
  const fs::path dir = temp_dir();
  // [[1, 2, 3], [4, 5, 6]] stored column-major.
  write_raw(dir / "fortran.npy", npy_file("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }",
                                          bytes_of<float>({1, 4, 2, 5, 3, 6})));
  REQUIRE((rasr::formats::read_npy_float(dir / "fortran.npy") == xt::xarray<float>{{1, 2, 3}, {4, 5, 6}}));

  std::string be = bytes_of<double>({1.25, -3.0});
  for (std::size_t k = 0; k < be.size(); k += 8) std::reverse(be.begin() + k, be.begin() + k + 8);
  write_raw(dir / "be.npy", npy_file("{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }", be));
  REQUIRE((rasr::formats::read_npy_double(dir / "be.npy") == xt::xarray<double>{1.25, -3.0}));

  write_raw(dir / "v2.npy", npy_file("{'descr': '<i4', 'fortran_order': False, 'shape': (3,), }",
                                     bytes_of<std::int32_t>({7, -8, 9}), 2));
  REQUIRE((rasr::formats::read_npy_int64(dir / "v2.npy") == xt::xarray<std::int64_t>{7, -8, 9}));
  fs::remove_all(dir);
}

TEST_CASE("npy: errors name the file and the problem") {
  const fs::path dir = temp_dir();
  const auto message_of = [](const fs::path& path) {
    try {
      rasr::formats::read_npy_float(path);
    } catch (const rasr::Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  write_raw(dir / "magic.npy", "not numpy at all");
  CHECK_THAT(message_of(dir / "magic.npy"), Catch::Contains("magic.npy") && Catch::Contains("bad magic"));

  write_raw(dir / "short.npy", npy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }",
                                        bytes_of<float>({1, 2})));
  CHECK_THAT(message_of(dir / "short.npy"), Catch::Contains("short.npy") && Catch::Contains("truncated"));

  write_raw(dir / "complex.npy", npy_file("{'descr': '<c8', 'fortran_order': False, 'shape': (1,), }",
                                          bytes_of<float>({1, 2})));
  CHECK_THAT(message_of(dir / "complex.npy"), Catch::Contains("complex.npy") && Catch::Contains("<c8"));

  write_raw(dir / "ints.npy", npy_file("{'descr': '<i8', 'fortran_order': False, 'shape': (1,), }",
                                       bytes_of<std::int64_t>({1})));
  CHECK_THAT(message_of(dir / "ints.npy"), Catch::Contains("ints.npy") && Catch::Contains("int64") &&
                                               Catch::Contains("expected float32 or float64"));

  write_raw(dir / "header.npy", npy_file("{'descr': '<f4', 'shape': (1,), }", bytes_of<float>({1})));
  CHECK_THAT(message_of(dir / "header.npy"), Catch::Contains("header.npy") && Catch::Contains("fortran_order"));

  // Empty, but its strides overflow (a fuzz finding: xtensor computed them from this shape).
  write_raw(dir / "strides.npy", npy_file("{'descr': '<f4', 'fortran_order': True, 'shape': (0, 4294967296, "
                                          "4294967296), }", ""));
  CHECK_THAT(message_of(dir / "strides.npy"), Catch::Contains("strides.npy") && Catch::Contains("64 bits"));
  write_raw(dir / "empty.npy", npy_file("{'descr': '<f4', 'fortran_order': False, 'shape': (0, 3), }", ""));
  CHECK(rasr::formats::read_npy_float(dir / "empty.npy").shape()[1] == 3);

  CHECK_THAT(message_of(dir / "absent.npy"), Catch::Contains("absent.npy") && Catch::Contains("cannot open"));
  CHECK_THROWS_AS(rasr::formats::read_npy_float(dir / "absent.npy"), rasr::IoError);  // the OS refused the open
  CHECK_THROWS_AS(rasr::formats::read_npy_float(dir / "magic.npy"), rasr::FormatError);
  fs::remove_all(dir);
}

TEST_CASE("npy: any expression is written in C order; buffers are written in place") {
  const fs::path dir = temp_dir();
  // A transposed view and a column-major container: their values, not their memory, in C order.
  const xt::xarray<float> m = {{1, 2, 3}, {4, 5, 6}};
  rasr::formats::write_npy(dir / "t.npy", xt::transpose(m));
  REQUIRE((rasr::formats::read_npy_float(dir / "t.npy") == xt::xarray<float>{{1, 4}, {2, 5}, {3, 6}}));
  const xt::xarray<float, xt::layout_type::column_major> cm = m;
  rasr::formats::write_npy(dir / "cm.npy", cm);
  REQUIRE(rasr::formats::npy_bytes(cm) == rasr::formats::npy_bytes(m));
  // A buffer of one's own, adapted without a copy, gives the same file as a container.
  const std::vector<float> buffer = {1, 2, 3, 4, 5, 6};
  REQUIRE(rasr::formats::npy_bytes(xt::adapt(buffer, std::vector<std::size_t>{2, 3})) == rasr::formats::npy_bytes(m));
  fs::remove_all(dir);
}

TEST_CASE("npy: a failed write leaves no file behind") {
  const fs::path dir = temp_dir();
  const xt::xarray<float> a = {1.0f, 2.0f};
  write_raw(dir / "plain", "a file where a folder should be");
  CHECK_THROWS_WITH(rasr::formats::write_npy(dir / "plain" / "a.npy", a), Catch::Contains("plain"));
  CHECK_FALSE(fs::exists(dir / "plain" / "a.npy"));
  CHECK(fs::is_regular_file(dir / "plain"));
  fs::remove_all(dir);
}

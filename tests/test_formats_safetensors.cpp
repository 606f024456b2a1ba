#include <catch2/catch.hpp>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/formats/safetensors.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::formats::DType;

namespace {

fs::path temp_dir() {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_safetensors_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

// A file from a header text and a data section.
void write_raw(const fs::path& path, const std::string& header, const std::string& data) {
  std::ofstream out(path, std::ios::binary);
  const std::uint64_t n = header.size();
  for (int i = 0; i < 8; ++i) out.put(static_cast<char>((n >> (8 * i)) & 0xff));
  out << header << data;
}

std::string error_of(const fs::path& path) {
  try {
    rasr::formats::SafetensorsFile file(path);
  } catch (const rasr::Error& e) {
    return e.what();
  }
  return "no error";
}

template <class T>
std::vector<std::byte> bytes_of(std::initializer_list<T> values) {
  std::vector<std::byte> out(values.size() * sizeof(T));
  std::memcpy(out.data(), values.begin(), out.size());
  return out;
}

}  // namespace

TEST_CASE("safetensors: the fixture holds the same tensors as the .pth checkpoint") {
  const fs::path dir = fs::path(RASR_TEST_DATA) / "mast3r";
  const rasr::formats::SafetensorsFile file(dir / "model.safetensors");
  REQUIRE(file.metadata().at("format") == "pt");
  const auto& patch = file.tensor("patch_embed.proj.weight");
  REQUIRE(patch.dtype == DType::float32);
  REQUIRE(patch.shape == std::vector<std::int64_t>{32, 3, 16, 16});

  const rasr::formats::Value pth = rasr::formats::load_torch_checkpoint(dir / "model.pth");
  const rasr::formats::Value& state = pth.at("model");
  std::size_t compared = 0;
  for (const std::string& name : file.names()) {
    INFO(name);
    const rasr::formats::Value* v = state.find(name);
    REQUIRE(v != nullptr);
    const rasr::formats::Tensor& expected = v->array();
    const xt::xarray<float> got = file.read_float(name);
    REQUIRE(std::vector<std::int64_t>(got.shape().begin(), got.shape().end()) == expected.shape());
    REQUIRE(std::vector<float>(got.begin(), got.end()) == expected.to_float32());
    ++compared;
  }
  REQUIRE(compared > 600);
  REQUIRE(compared == file.names().size());
}

TEST_CASE("safetensors: write, read back and convert half precision") {
  const fs::path dir = temp_dir();
  std::vector<rasr::formats::SafetensorsEntry> tensors;
  tensors.push_back({"a.weight", DType::float32, {2, 2}, bytes_of<float>({1.0f, -2.5f, 3.0f, 0.0f})});
  tensors.push_back({"b", DType::float64, {3}, bytes_of<double>({0.5, 1e10, -0.25})});
  // F16: 1.0 = 0x3c00, -2.0 = 0xc000, 65504 = 0x7bff, smallest subnormal 2^-24 = 0x0001.
  tensors.push_back({"h", DType::float16, {4}, bytes_of<std::uint16_t>({0x3c00, 0xc000, 0x7bff, 0x0001})});
  // BF16: 1.0 = 0x3f80, -inf = 0xff80.
  tensors.push_back({"bf", DType::bfloat16, {2}, bytes_of<std::uint16_t>({0x3f80, 0xff80})});
  tensors.push_back({"ids", DType::int64, {1}, bytes_of<std::int64_t>({42})});
  rasr::formats::write_safetensors(dir / "t.safetensors", tensors, {{"format", "pt"}});

  const rasr::formats::SafetensorsFile file(dir / "t.safetensors");
  REQUIRE(file.names() == std::vector<std::string>{"a.weight", "b", "h", "bf", "ids"});
  REQUIRE((file.read_float("a.weight") == xt::xarray<float>{{1.0f, -2.5f}, {3.0f, 0.0f}}));
  REQUIRE((file.read_float("b") == xt::xarray<float>{0.5f, 1e10f, -0.25f}));
  REQUIRE((file.read_float("h") == xt::xarray<float>{1.0f, -2.0f, 65504.0f, std::ldexp(1.0f, -24)}));
  float into[3] = {0, 0, 7.0f};  // straight into a buffer of one's own: exactly its elements
  file.read_float("b", into);
  REQUIRE(std::vector<float>(into, into + 3) == std::vector<float>{0.5f, 1e10f, -0.25f});
  const auto bf = file.read_float("bf");
  REQUIRE(bf[0] == 1.0f);
  REQUIRE(std::isinf(bf[1]));
  REQUIRE(bf[1] < 0);
  REQUIRE(file.tensor("ids").dtype == DType::int64);
  REQUIRE(file.metadata().at("format") == "pt");
  // Tensor data is 8-byte aligned in the file.
  REQUIRE(reinterpret_cast<std::uintptr_t>(file.tensor("a.weight").data) % 8 == 0);
  CHECK_THROWS_WITH(file.read_float("ids"), Catch::Contains("'ids'") && Catch::Contains("I64"));
  CHECK_THROWS_WITH(file.tensor("nope"), Catch::Contains("t.safetensors") && Catch::Contains("'nope'"));
  fs::remove_all(dir);
}

TEST_CASE("safetensors: malformed files give errors naming the file and tensor") {
  const fs::path dir = temp_dir();
  write_raw(dir / "json.safetensors", "{not json", "");
  CHECK_THAT(error_of(dir / "json.safetensors"), Catch::Contains("json.safetensors") && Catch::Contains("JSON"));

  write_raw(dir / "range.safetensors", R"({"w":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}})",
            std::string(8, '\0'));
  CHECK_THAT(error_of(dir / "range.safetensors"), Catch::Contains("'w'") && Catch::Contains("outside"));

  write_raw(dir / "size.safetensors", R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})",
            std::string(8, '\0'));
  CHECK_THAT(error_of(dir / "size.safetensors"), Catch::Contains("'w'") && Catch::Contains("(3,)"));

  write_raw(dir / "dtype.safetensors", R"({"w":{"dtype":"C64","shape":[1],"data_offsets":[0,8]}})",
            std::string(8, '\0'));
  CHECK_THAT(error_of(dir / "dtype.safetensors"), Catch::Contains("'w'") && Catch::Contains("C64"));

  write_raw(dir / "fields.safetensors", R"({"w":{"dtype":"F32","shape":[1]}})", std::string(4, '\0'));
  CHECK_THAT(error_of(dir / "fields.safetensors"), Catch::Contains("'w'") && Catch::Contains("data_offsets"));

  {
    std::ofstream out(dir / "length.safetensors", std::ios::binary);
    const std::uint64_t n = 1u << 30;
    out.write(reinterpret_cast<const char*>(&n), 8);
    out << "{}";
  }
  CHECK_THAT(error_of(dir / "length.safetensors"), Catch::Contains("length.safetensors") &&
                                                       Catch::Contains("exceeds the file size"));
  write_raw(dir / "tiny.safetensors", "", "");
  std::filesystem::resize_file(dir / "tiny.safetensors", 3);
  CHECK_THAT(error_of(dir / "tiny.safetensors"), Catch::Contains("tiny.safetensors"));
  CHECK_THROWS_AS(rasr::formats::SafetensorsFile(dir / "absent.safetensors"), rasr::IoError);
  CHECK_THROWS_AS(rasr::formats::SafetensorsFile(dir / "json.safetensors"), rasr::FormatError);
  fs::remove_all(dir);
}

// .npy: magic, header dict, shape and data.
#include <cstdlib>
#include <cstring>

#include "fuzz_common.hpp"
#include "rasr/formats/npy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto array = rasr::formats::parse_npy(reinterpret_cast<const std::byte*>(data), size, "fuzz.npy");
    volatile std::size_t sink = array.bytes.size() + static_cast<std::size_t>(array.element_count());
    (void)sink;
    // The typed readers convert from the file's own bytes (no normalised copy when the file is
    // little-endian C order): their elements must be parse_npy's, bit for bit.
    const auto path = rasr::fuzz::scratch_file("fuzz.npy", data, size);
    if (array.type == rasr::formats::DType::float32) {
      const auto typed = rasr::formats::read_npy_float(path);
      if (typed.size() * 4 != array.bytes.size() ||
          (typed.size() && std::memcmp(typed.data(), array.bytes.data(), array.bytes.size()) != 0))
        std::abort();
    } else if (array.type == rasr::formats::DType::int64) {
      const auto typed = rasr::formats::read_npy_int64(path);
      if (typed.size() * 8 != array.bytes.size() ||
          (typed.size() && std::memcmp(typed.data(), array.bytes.data(), array.bytes.size()) != 0))
        std::abort();
    } else if (array.type == rasr::formats::DType::boolean) {
      const auto typed = rasr::formats::read_npy_bool(path);
      if (typed.size() != array.bytes.size()) std::abort();
      for (std::size_t i = 0; i < typed.size(); ++i)
        if (typed.data()[i] != (array.bytes[i] != std::byte{0})) std::abort();
    }
  });
  return 0;
}

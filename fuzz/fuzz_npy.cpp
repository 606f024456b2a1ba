// .npy: magic, header dict, shape and data.
#include "fuzz_common.hpp"
#include "rasr/formats/npy.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto array = rasr::formats::parse_npy(reinterpret_cast<const std::byte*>(data), size, "fuzz.npy");
    volatile std::size_t sink = array.bytes.size() + static_cast<std::size_t>(array.element_count());
    (void)sink;
  });
  return 0;
}

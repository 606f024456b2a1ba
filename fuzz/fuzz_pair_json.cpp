// A PairUAV pair JSON (image names and labels).
#include <string_view>

#include "fuzz_common.hpp"
#include "rasr/io/dataset.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto labels =
        rasr::io::parse_pair_json(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz/pair.json");
    if (!labels.image_a.empty() && labels.image_a.size() > size) __builtin_trap();
  });
  return 0;
}

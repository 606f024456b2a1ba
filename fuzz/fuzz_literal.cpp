// The .pth model string (a Python constructor call) and relaxed JSON (config.json with Infinity).
#include <string>

#include "fuzz_common.hpp"
#include "rasr/formats/literal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  for (bool call : {true, false}) {
    rasr::fuzz::expect_rasr_errors_only([&] {
      const auto value = call ? rasr::formats::parse_python_call(text, "fuzz: args/model")
                              : rasr::formats::parse_relaxed_json(text, "fuzz config.json");
      // Whatever parsed must be printable (valid UTF-8 strings): messages dump() values.
      volatile std::size_t sink = value.dump().size();
      (void)sink;
    });
  }
  return 0;
}

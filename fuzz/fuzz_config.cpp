// The calibration config (lastmeter_config.json) and the heading transform JSON.
#include <nlohmann/json.hpp>

#include "fuzz_common.hpp"
#include "rasr/io/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json document;
  try {
    // What load_calibration_config and load_heading_transform do with the file's text.
    document = rasr::io::parse_json_text(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.json");
  } catch (const rasr::ConfigError&) {
    return 0;
  }
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto config = rasr::io::parse_calibration_config(document, "fuzz_config.json");
    const auto again = rasr::io::parse_calibration_config(rasr::io::to_json(config), "round trip");
    (void)again;
  });
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto heading = rasr::io::parse_heading_transform(document, "fuzz_heading.json");
    volatile double sink = heading(12.5);
    (void)sink;
  });
  return 0;
}

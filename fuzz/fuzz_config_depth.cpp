// The JSON configs read from files, their unknown keys nested to a depth the input chooses: the
// first two bytes give a depth (up to 65535) at which the rest sits, under an unknown key of
// heading_transform.json and of lastmeter_config.json. Whatever the depth, the readers must
// refuse or accept without recursing on it (a stack overflow is a crash here).
#include <string>

#include "fuzz_common.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/io/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const std::size_t depth = static_cast<std::size_t>(data[0]) << 8 | data[1];
  const std::string body(reinterpret_cast<const char*>(data) + 2, size - 2);
  const std::string value = std::string(depth, '[') + (body.empty() ? "0" : body) + std::string(depth, ']');
  const std::string heading = R"({"scale": 1.014, "bias": 1.2, "snap_step": 20, "provenance": )" + value + "}";
  const auto heading_path = rasr::fuzz::scratch_file("heading_transform.json",
                                                     reinterpret_cast<const std::uint8_t*>(heading.data()), heading.size());
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto t = rasr::io::load_heading_transform(heading_path);
    // Accepted only within the limit: the value's own arrays add to `depth`.
    if (depth + 1 > rasr::formats::kMaxNestingDepth) __builtin_trap();
    volatile double sink = t(12.5);
    (void)sink;
  });
  // A release-shaped config with the value under an unknown top-level key, kept as metadata and
  // written back by to_json.
  const std::string config =
      R"({"provenance": )" + value +
      R"(, "stacker_candidate": {"gate": "head0", "boundaries": [], "weights": [[1.0]]},)"
      R"( "params": {"0": {"pos": {"scale": 1, "bias": 0, "step": 2.5}, "neg": {"scale": 1, "bias": 0, "step": 2.5}}}})";
  const auto config_path =
      rasr::fuzz::scratch_file("lastmeter_config.json", reinterpret_cast<const std::uint8_t*>(config.data()), config.size());
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto c = rasr::io::load_calibration_config(config_path);
    const auto again = rasr::io::parse_calibration_config(rasr::io::to_json(c), "round trip");
    (void)again;
  });
  return 0;
}

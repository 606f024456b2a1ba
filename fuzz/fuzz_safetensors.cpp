// safetensors: header JSON, offsets and the tensor data.
#include "fuzz_common.hpp"
#include "rasr/formats/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::expect_rasr_errors_only([&] {
    const rasr::formats::SafetensorsFile file(rasr::fuzz::scratch_file("fuzz.safetensors", data, size));
    for (const auto& name : file.names()) {
      try {
        const auto values = file.read_float(name);
        volatile float sink = values.size() ? values.data()[values.size() - 1] : 0.f;
        (void)sink;
      } catch (const rasr::Error&) {
      }
    }
  });
  return 0;
}

// Precision names and the CPU check for bf16 (rasr/cpu_features.hpp; no LibTorch here).
#include <string>

#include <fmt/format.h>

#include "rasr/backbone.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone {

const char* to_string(Precision precision) noexcept { return precision == Precision::bf16 ? "bf16" : "fp32"; }

Precision parse_precision(const std::string& text) {
  if (text == "fp32") return Precision::fp32;
  if (text == "bf16") return Precision::bf16;
  throw InvalidArgument(fmt::format("precision '{}' is not one of fp32, bf16", text));
}

void require_precision(Precision precision, const CpuFeatures& cpu) {
  if (precision != Precision::bf16 || cpu.bf16()) return;
  throw ConfigError(fmt::format(
      "precision bf16 needs a CPU with AVX512-BF16 or AMX-BF16 (and AVX-512 F/BW/VL/DQ enabled by the OS); this "
      "CPU has: {}. bf16 is not emulated: use precision fp32", cpu.summary()));
}

}  // namespace rasr::backbone

// Precision and DPT convolution names, and the CPU check for bf16 (rasr/cpu_features.hpp; no
// LibTorch here).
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

std::string dpt_conv_name(int tile) {
  switch (tile) {
    case 0: return "direct";
    case 2: return "winograd2";
    case 4: return "winograd4";
    default: throw InvalidArgument(fmt::format("dpt_winograd_tile {} is not one of 0, 2, 4", tile));
  }
}

int parse_dpt_conv(const std::string& text) {
  for (int tile : {0, 2, 4})
    if (text == dpt_conv_name(tile)) return tile;
  throw InvalidArgument(fmt::format("DPT convolution '{}' is not one of direct, winograd2, winograd4", text));
}

void require_precision(Precision precision, const CpuFeatures& cpu) {
  if (precision != Precision::bf16 || cpu.bf16()) return;
  throw ConfigError(fmt::format(
      "precision bf16 needs a CPU with AVX512-BF16 or AMX-BF16 (and AVX-512 F/BW/VL/DQ enabled by the OS); this "
      "CPU has: {}. bf16 is not emulated: use precision fp32", cpu.summary()));
}

}  // namespace rasr::backbone

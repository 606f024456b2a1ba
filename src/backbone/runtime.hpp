#pragma once
// The backbone's process-wide runtime (runtime.cpp), as the model needs it before loading.
#include "rasr/backbone.hpp"

namespace rasr::backbone::detail {

// Throws rasr::ConfigError unless `precision` runs natively here: the CPU's instructions and
// LibTorch's oneDNN.
void check_precision(Precision precision);
// Throws rasr::InvalidArgument unless tile is 0, 2 or 4 (Mast3rConfig::dpt_winograd_tile).
void check_dpt_winograd_tile(int tile);
// Once per process before the first model: the allocator's tuning.
void prepare_runtime();

}  // namespace rasr::backbone::detail

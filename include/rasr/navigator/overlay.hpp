#pragma once
// A picture of one command (rasr-run --overlay DIR): the current view with the heading drawn as
// an arrow from the image centre (straight up: heading 0; leaning right: positive headings), its
// length growing with |distance| (pointing the opposite way for a negative distance: fly
// backwards), the numbers, the intervals and the status written on it, and a frame in the
// status's colour (green ok, amber degraded, blue same_view, red failed or cancelled). Compiled in
// rasr::navigator (OpenCV).
#include <filesystem>

#include "rasr/command.hpp"
#include "rasr/export.hpp"

namespace rasr {

// Draws `command` on the image file `current` and writes the PNG `out` (to a temporary name in
// its folder, then renamed). Throws rasr::InputError naming `current` when it does not decode
// and rasr::IoError naming `out` when it cannot be written. A failed or cancelled command gets
// its status and reason only.
RASR_API void write_command_overlay(const std::filesystem::path& current, const Command& command,
                                    const std::filesystem::path& out);

}  // namespace rasr

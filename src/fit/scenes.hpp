#pragma once
// The number of scenes of a table: what the fit and the ablation both report.
#include <cstddef>
#include <cstdint>
#include <set>

#include "rasr/fit/table.hpp"

namespace rasr::fit::detail {

inline std::size_t count_scenes(const LabelledTable& table) {
  return std::set<std::uint32_t>(table.scene.begin(), table.scene.end()).size();
}

}  // namespace rasr::fit::detail

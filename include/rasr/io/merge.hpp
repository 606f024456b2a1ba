#pragma once
// Deprecated: this header moved to rasr/batch/merge.hpp, and its names from rasr::io to
// rasr::batch (the batch engines' component, rasr::batch, which the tools link). This forward and
// the names below stay for one release so that embedding code keeps building; include the new
// path and link rasr::batch. A note, not a warning (a -Werror build keeps building); renamed
// names carry [[deprecated]].
#pragma message("rasr/io/merge.hpp is deprecated: include rasr/batch/merge.hpp (namespace rasr::batch)")
#include "rasr/batch/merge.hpp"

namespace rasr::io {
using MergeOptions [[deprecated("use rasr::batch::MergeOptions")]] = batch::MergeOptions;
using MergeReport [[deprecated("use rasr::batch::MergeReport")]] = batch::MergeReport;

[[deprecated("use rasr::batch::merge_shards")]] inline batch::MergeReport merge_shards(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out,
                                      const batch::MergeOptions& options = {}) {
  return batch::merge_shards(shards, out, options);
}
}  // namespace rasr::io

#pragma once
// Deprecated: this header moved to rasr/batch/evaluation.hpp, and its names from rasr::io to
// rasr::batch (the batch engines' component, rasr::batch, which the tools link). This forward and
// the names below stay for one release so that embedding code keeps building; include the new
// path and link rasr::batch. A note, not a warning (a -Werror build keeps building); renamed
// names carry [[deprecated]].
#pragma message("rasr/io/evaluation.hpp is deprecated: include rasr/batch/evaluation.hpp (namespace rasr::batch)")
#include "rasr/batch/evaluation.hpp"

namespace rasr::io {
[[deprecated("use rasr::batch::load_ground_truth")]] inline std::vector<batch::Label> load_ground_truth(const std::filesystem::path& csv_or_json_dir) {
  return batch::load_ground_truth(csv_or_json_dir);
}
[[deprecated("use rasr::batch::evaluate")]] inline Metrics evaluate(const std::vector<batch::Label>& predictions, const std::vector<batch::Label>& truth,
                                                          const MetricsOptions& options = {}) {
  return batch::evaluate(predictions, truth, options);
}
[[deprecated("use rasr::batch::metrics_json")]] inline std::string metrics_json(const Metrics& metrics, const MetricsOptions& options) {
  return batch::metrics_json(metrics, options);
}
}  // namespace rasr::io

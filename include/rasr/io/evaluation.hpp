#pragma once
// Scoring a PairUAV result.txt against ground truth (what rasr-eval runs).
#include <filesystem>
#include <vector>

#include "rasr/metrics.hpp"

namespace rasr::io {

struct Label {
  double heading_deg = 0;
  double distance_m = 0;
};

// Ground truth in the challenge's order: a CSV with heading_num and range_num columns, or a
// PairUAV JSON directory (<dir>/<scene>/<pair>.json with heading_num/range_num, ordered by scene
// then file, numeric-aware). Errors name the file and row or key.
std::vector<Label> load_ground_truth(const std::filesystem::path& csv_or_json_dir);

// result.txt: one "heading distance" line per pair. Errors name the line.
std::vector<Label> load_result_txt(const std::filesystem::path& path);

// Throws rasr::InputError when the counts differ (naming the first line without a partner).
Metrics evaluate(const std::vector<Label>& predictions, const std::vector<Label>& truth,
                 const MetricsOptions& options = {});

}  // namespace rasr::io

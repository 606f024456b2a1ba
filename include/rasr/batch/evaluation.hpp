#pragma once
// Scoring a PairUAV result.txt (read by rasr/io/result_txt.hpp) against ground truth (what
// rasr-eval runs).
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/io/result_txt.hpp"  // Label; result.txt is read by io::load_result_txt
#include "rasr/metrics.hpp"

namespace rasr::batch {

using Label = io::Label;  // (heading, distance): a ground-truth label or a result.txt line

// Ground truth in the challenge's order: a CSV with heading_num and range_num columns, or a
// PairUAV JSON directory (<dir>/<scene>/<pair>.json with heading_num/range_num, ordered by scene
// then file, numeric-aware). Errors name the file and row or key; a label that is not finite and
// a truth without rows are refused.
std::vector<Label> load_ground_truth(const std::filesystem::path& csv_or_json_dir);

// Throws rasr::InputError when the counts differ (naming the first line without a partner) or
// there are no pairs (a mean over nothing is no score).
Metrics evaluate(const std::vector<Label>& predictions, const std::vector<Label>& truth,
                 const MetricsOptions& options = {});

// rasr-eval's JSON report. Throws rasr::InputError rather than write a metric that is not finite
// (JSON has no nan or inf).
std::string metrics_json(const Metrics& metrics, const MetricsOptions& options);

}  // namespace rasr::batch

#include "rasr/batch/evaluation.hpp"

#include <fmt/format.h>

#include <cmath>
#include <string>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/dataset.hpp"

namespace rasr::batch {
using namespace rasr::io;  // moved from io: the engine reads and writes through io throughout
namespace fs = std::filesystem;

namespace {

std::vector<Label> truth_from_csv(const fs::path& path) {
  CsvReader reader(path);
  const std::size_t heading = reader.require_column("heading_num");
  const std::size_t range = reader.require_column("range_num");
  std::vector<Label> labels;
  while (reader.next()) {
    const double h = reader.number(heading), d = reader.number(range);
    if (!std::isfinite(h) || !std::isfinite(d)) {
      throw InputError(fmt::format("{}: heading_num and range_num must be finite, got {} and {}", reader.where(), h, d));
    }
    labels.push_back({h, d});
  }
  if (labels.empty()) throw InputError(fmt::format("{}: no rows (a header only): nothing to score against", path.string()));
  return labels;
}

std::vector<Label> truth_from_json_dir(const fs::path& dir) {
  std::vector<Label> labels;
  for (const PairFile& pair : list_pairs(dir)) {
    const PairLabels json = read_pair_json(pair.json_path);
    if (std::isnan(json.heading_num) || std::isnan(json.range_num)) {
      throw InputError(fmt::format("{}: missing heading_num or range_num", pair.json_path.string()));
    }
    labels.push_back({json.heading_num, json.range_num});
  }
  if (labels.empty()) throw InputError(fmt::format("{}: no pair JSON files found", dir.string()));
  return labels;
}

}  // namespace

std::vector<Label> load_ground_truth(const fs::path& path) {
  if (fs::is_directory(path)) return truth_from_json_dir(path);
  return truth_from_csv(path);
}

Metrics evaluate(const std::vector<Label>& predictions, const std::vector<Label>& truth, const MetricsOptions& options) {
  if (predictions.size() != truth.size()) {
    throw InputError(fmt::format("line count mismatch: {} predictions but {} labels (line {} has no partner)",
                                 predictions.size(), truth.size(), std::min(predictions.size(), truth.size()) + 1));
  }
  if (truth.empty()) throw InputError("batch::evaluate: no pairs to score (a score of nothing would read as perfect)");
  MetricsAccumulator acc(options);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    acc.add(predictions[i].heading_deg, predictions[i].distance_m, truth[i].heading_deg, truth[i].distance_m);
  }
  return acc.result();
}

std::string metrics_json(const Metrics& m, const MetricsOptions& options) {
  for (const double v : {m.distance_rel_error, m.angle_rel_error, m.final_score, m.distance_mae_m, m.heading_mae_deg,
                         options.distance_floor, options.angle_floor}) {
    // JSON has no nan or inf, and a report that held one would mean nothing.
    if (!std::isfinite(v)) throw InputError("batch::metrics_json: a metric is not finite (nan or inf in the inputs?)");
  }
  return fmt::format(
      "{{\n  \"count\": {},\n  \"distance_rel_error\": {:.9g},\n  \"angle_rel_error\": {:.9g},\n"
      "  \"final_score\": {:.9g},\n  \"distance_mae_m\": {:.9g},\n  \"heading_mae_deg\": {:.9g},\n"
      "  \"distance_floor\": {},\n  \"angle_floor\": {}\n}}\n",
      m.count, m.distance_rel_error, m.angle_rel_error, m.final_score, m.distance_mae_m, m.heading_mae_deg,
      options.distance_floor, options.angle_floor);
}

}  // namespace rasr::batch

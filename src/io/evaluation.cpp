#include "rasr/io/evaluation.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <string>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/dataset.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

namespace {

std::vector<Label> truth_from_csv(const fs::path& path) {
  CsvReader reader(path);
  const std::size_t heading = reader.require_column("heading_num");
  const std::size_t range = reader.require_column("range_num");
  std::vector<Label> labels;
  while (reader.next()) labels.push_back({reader.number(heading), reader.number(range)});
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

std::vector<Label> load_result_txt(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open", path.string()));
  std::vector<Label> out;
  std::string line;
  std::size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t space = line.find(' ');
    double h = 0, d = 0;
    if (space == std::string::npos || !try_parse_double(std::string_view(line).substr(0, space), h) ||
        !try_parse_double(std::string_view(line).substr(space + 1), d)) {
      throw InputError(fmt::format("{}, line {}: expected \"heading distance\", got '{}'", path.string(), number, line));
    }
    out.push_back({h, d});
  }
  return out;
}

Metrics evaluate(const std::vector<Label>& predictions, const std::vector<Label>& truth, const MetricsOptions& options) {
  if (predictions.size() != truth.size()) {
    throw InputError(fmt::format("line count mismatch: {} predictions but {} labels (line {} has no partner)",
                                 predictions.size(), truth.size(), std::min(predictions.size(), truth.size()) + 1));
  }
  MetricsAccumulator acc(options);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    acc.add(predictions[i].heading_deg, predictions[i].distance_m, truth[i].heading_deg, truth[i].distance_m);
  }
  return acc.result();
}

}  // namespace rasr::io

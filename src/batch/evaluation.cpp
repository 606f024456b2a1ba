#include "rasr/batch/evaluation.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/limits.hpp"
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

std::vector<Label> load_result_txt(const fs::path& path) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(formats::open_input_file(path), &std::fclose);
  std::vector<Label> out;
  std::string line, pending;
  std::size_t number = 0;
  auto parse = [&](std::string_view text) {
    ++number;
    if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
    const std::size_t space = text.find(' ');
    double h = 0, d = 0;
    if (space == std::string::npos || !try_parse_double(text.substr(0, space), h) ||
        !try_parse_double(text.substr(space + 1), d)) {
      throw InputError(fmt::format("{}, line {}: expected \"heading distance\", got '{}'", path.string(), number,
                                   text.substr(0, 80)));
    }
    if (!std::isfinite(h) || !std::isfinite(d)) {
      throw InputError(fmt::format("{}, line {}: heading and distance must be finite numbers, got '{}'", path.string(),
                                   number, text));
    }
    out.push_back({h, d});
  };
  std::vector<char> chunk(std::size_t{1} << 20);
  while (const std::size_t n = std::fread(chunk.data(), 1, chunk.size(), file.get())) {
    const char* p = chunk.data();
    const char* const end = p + n;
    while (const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)))) {
      if (pending.empty()) {
        parse(std::string_view(p, static_cast<std::size_t>(nl - p)));
      } else {
        pending.append(p, nl);
        parse(pending);
        pending.clear();
      }
      p = nl + 1;
    }
    pending.append(p, end);
    if (pending.size() > formats::kMaxCsvRecordBytes) {
      throw InputError(fmt::format("{}, line {}: more than {} bytes without a line end", path.string(), number + 1,
                                   formats::kMaxCsvRecordBytes));
    }
  }
  if (std::ferror(file.get())) throw IoError(path, errno, "read failed");
  if (!pending.empty()) {
    throw InputError(fmt::format("{}, line {}: torn last line (no line end): the file was cut off while being written",
                                 path.string(), number + 1));
  }
  if (out.empty()) throw InputError(fmt::format("{}: empty (no predictions): nothing to score", path.string()));
  return out;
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

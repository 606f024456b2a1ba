// The split job's values as text: stages parsed and printed, its files named, summary.json.
#include <fmt/format.h>

#include <algorithm>

#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/pipeline/split_job.hpp"

namespace rasr::pipeline {
namespace fs = std::filesystem;

namespace {

nlohmann::json stage_json(const StageReport& s) {
  return {{"selected", s.selected}, {"ran", s.ran},           {"seconds", s.seconds},
          {"note", s.note},         {"settings", s.settings}};
}

}  // namespace

SplitStages SplitStages::parse(const std::string& text) {
  SplitStages s{false, false, false};
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string name = text.substr(start, comma - start);
    if (name == "all") s = SplitStages{};
    else if (name == "extract") s.extract = true;
    else if (name == "heads") s.heads = true;
    else if (name == "calibrate") s.calibrate = true;
    else {
      throw InvalidArgument("unknown stage \"" + name + "\" in \"" + text +
                            "\": use extract, heads, calibrate (comma-separated) or all");
    }
    start = comma + 1;
  }
  return s;
}

std::string SplitStages::to_string() const {
  std::string out;
  for (auto [on, name] : {std::pair{extract, "extract"}, {heads, "heads"}, {calibrate, "calibrate"}}) {
    if (on) out += (out.empty() ? "" : ",") + std::string(name);
  }
  return out;
}

SplitJobFiles split_job_files(const fs::path& out, long long num_shards, long long shard_id) {
  SplitJobFiles f;
  f.features = out / "features.csv";
  f.heading = out / "heading_predictions.csv";
  f.heads_dir = out / "heads";
  f.result_txt = out / "result.txt";
  f.result_zip = out / "result.zip";
  f.summary = out / "summary.json";
  f.invalid_rows = out / "invalid_rows.csv";
  if (num_shards > 1) {
    f.shard_features = out / "shards" / fmt::format("features_{}.csv", shard_id);
    f.shard_heading = out / "shards" / fmt::format("heading_predictions_{}.csv", shard_id);
    f.shard_summary = out / "shards" / fmt::format("summary_{}.json", shard_id);
  }
  return f;
}

std::string SplitJobSummary::to_json() const {
  nlohmann::json stages_json = nlohmann::json::object();
  for (const auto& s : stages) stages_json[s.name] = stage_json(s);
  nlohmann::json invalid_json = nlohmann::json::array();
  for (const auto& r : invalid) {
    invalid_json.push_back(
        {{"manifest_index", r.manifest_index}, {"json_rel_path", r.json_rel_path}, {"failure_reason", r.failure_reason}});
  }
  nlohmann::json j = {{"total_pairs", total_pairs},
                      {"rows", rows},
                      {"self_pairs", self_pairs},
                      {"invalid_rows", invalid_rows},
                      {"invalid_examples", invalid_json},
                      {"heading", heading},
                      {"stages", stages_json},
                      {"seconds", seconds},
                      {"peak_rss_mb", static_cast<double>(peak_rss_bytes) / 1048576.0}};
  if (!files.result_txt.empty()) {
    j["result_txt"] = files.result_txt.string();
    j["result_zip"] = files.result_zip.string();
  }
  return j.dump(2) + "\n";
}

}  // namespace rasr::pipeline

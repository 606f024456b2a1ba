#include "rasr/io/progress.hpp"
#include "rasr/pipeline/split_job.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/heading_files.hpp"
#include "rasr/pipeline/extract.hpp"

namespace rasr::pipeline {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kInvalidShown = 10;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

bool file_exists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

// Make's rule: every output exists and none is older than any input.
bool up_to_date(const std::vector<fs::path>& outputs, const std::vector<fs::path>& inputs) {
  std::error_code ec;
  fs::file_time_type oldest_output = fs::file_time_type::max();
  for (const auto& o : outputs) {
    const auto t = fs::last_write_time(o, ec);
    if (ec) return false;
    oldest_output = std::min(oldest_output, t);
  }
  for (const auto& i : inputs) {
    const auto t = fs::last_write_time(i, ec);
    if (!ec && t > oldest_output) return false;
  }
  return true;
}

void require_input(const fs::path& p, const std::string& how) {
  if (!file_exists(p)) throw InputError(p.string() + " not found: " + how);
}

void say(const SplitJobOptions& o, const std::string& text) {
  if (o.progress) io::log(o.log, LogLevel::info, "rasr-pairuav: " + text);
}

// Every row whose is_valid is not true, and the number of rows.
std::vector<InvalidRow> invalid_rows_of(const fs::path& features, std::size_t& rows) {
  io::CsvReader csv(features);
  const std::size_t index = csv.require_column("manifest_index"), valid = csv.require_column("is_valid");
  const auto rel = csv.column("json_rel_path"), reason = csv.column("failure_reason");
  std::vector<InvalidRow> out;
  rows = 0;
  while (csv.next()) {
    ++rows;
    if (io::is_valid_flag(csv.field(valid))) continue;
    InvalidRow r;
    r.manifest_index = static_cast<std::size_t>(io::parse_int(csv.field(index), csv.where(index)));
    if (rel) r.json_rel_path = std::string(csv.field(*rel));
    if (reason) r.failure_reason = std::string(csv.field(*reason));
    out.push_back(std::move(r));
  }
  return out;
}

// Rows of a heading CSV without a finite heading_pred (a failed pair, or a geometric fit that
// found no rotation), as InvalidRows.
std::vector<InvalidRow> rows_without_heading(const fs::path& heading) {
  io::CsvReader csv(heading);
  const std::size_t index = csv.require_column("manifest_index"), value = csv.require_column("heading_pred");
  const auto rel = csv.column("json_rel_path");
  std::vector<InvalidRow> out;
  while (csv.next()) {
    double phi = 0;
    if (io::try_parse_double(csv.field(value), phi) && std::isfinite(phi)) continue;
    InvalidRow r;
    r.manifest_index = static_cast<std::size_t>(io::parse_int(csv.field(index), csv.where(index)));
    if (rel) r.json_rel_path = std::string(csv.field(*rel));
    r.failure_reason = "heading:no finite heading estimate (\"" + std::string(csv.field(value)) + "\")";
    out.push_back(std::move(r));
  }
  return out;
}

// A copy of a heading CSV in which a heading_pred that is not finite becomes 0 (what a submission
// must hold for a pair without an estimate; only with --allow-invalid).
void write_packaged_heading(const fs::path& heading, const fs::path& out) {
  io::CsvReader csv(heading);
  const std::size_t value = csv.require_column("heading_pred");
  formats::AtomicFile file(out);
  auto line_of = [](const std::vector<std::string>& fields) {
    std::string line;
    for (std::size_t i = 0; i < fields.size(); ++i) line += (i ? "," : "") + io::csv_field(fields[i]);
    return line + "\r\n";
  };
  file.write(line_of(csv.header()));
  std::vector<std::string> fields;
  while (csv.next()) {
    fields.assign(csv.fields(), std::string());
    for (std::size_t i = 0; i < fields.size(); ++i) fields[i] = std::string(csv.field(i));
    double phi = 0;
    if (!io::try_parse_double(fields[value], phi) || !std::isfinite(phi)) fields[value] = "0.000000";
    file.write(line_of(fields));
  }
  file.commit();
}

void write_invalid_rows(const fs::path& path, const std::vector<InvalidRow>& rows) {
  std::string text = "manifest_index,json_rel_path,failure_reason\r\n";
  for (const auto& r : rows) {
    text += fmt::format("{},{},{}\r\n", r.manifest_index, io::csv_field(r.json_rel_path), io::csv_field(r.failure_reason));
  }
  formats::write_file_atomically(path, text);
}

nlohmann::json stage_json(const StageReport& s) {
  return {{"selected", s.selected}, {"ran", s.ran},           {"seconds", s.seconds},
          {"note", s.note},         {"settings", s.settings}};
}

// The settings an earlier run recorded for `stage`; empty when none.
std::vector<std::string> previous_settings(const nlohmann::json& previous, const std::string& stage) {
  const auto st = previous.find("stages");
  if (st == previous.end() || !st->is_object() || !st->contains(stage)) return {};
  const auto& s = (*st)[stage];
  if (!s.contains("settings") || !s["settings"].is_array()) return {};
  std::vector<std::string> out;
  for (const auto& v : s["settings"]) {
    if (v.is_string()) out.push_back(v.get<std::string>());
  }
  return out;
}

std::string absolute_text(const fs::path& p) {
  std::error_code ec;
  const fs::path a = fs::absolute(p, ec);
  return (ec ? p : a).lexically_normal().string();
}

StageReport& stage(SplitJobSummary& s, const std::string& name) {
  for (auto& st : s.stages) {
    if (st.name == name) return st;
  }
  StageReport report;
  report.name = name;
  s.stages.push_back(report);
  return s.stages.back();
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
                      {"seconds", seconds}};
  if (!files.result_txt.empty()) {
    j["result_txt"] = files.result_txt.string();
    j["result_zip"] = files.result_zip.string();
  }
  return j.dump(2) + "\n";
}

// A dependency's exception leaves as a rasr::DependencyError naming the job folder.
SplitJobSummary run_split_job(const SplitJobOptions& o, const backbone::Mast3r* model) try {
  const auto job_start = Clock::now();
  if (o.out.empty()) throw InvalidArgument("pipeline::run_split_job: no output folder given (--out)");
  const bool sharded = o.num_shards > 1;
  if (sharded && (o.stages.heads || o.stages.calibrate)) {
    throw InvalidArgument(fmt::format(
        "--num-shards {} runs the extract stage of one shard only (--stage extract), not \"{}\": merge the shards with "
        "rasr-merge, then run --stage heads,calibrate",
        o.num_shards, o.stages.to_string()));
  }
  if (!o.stages.extract && !o.stages.heads && !o.stages.calibrate) throw InvalidArgument("no stage selected");

  // Models first: a missing head or checkpoint fails before hours of extraction.
  const NavigatorConfig models = resolve_navigator_config(o.models, o.stages.extract && !model);
  const bool ridge = !models.heading_model.empty();
  const SplitJobFiles files = split_job_files(o.out, o.num_shards, o.shard_id);
  std::vector<fs::path> head_csvs;
  for (const auto& h : models.heads) head_csvs.push_back(files.heads_dir / io::head_output_file(io::head_name(h)));
  std::optional<Calibration> calibration;
  if (o.stages.calibrate || o.stages.heads) {
    calibration = io::load_calibration(models.calibration, models.heading_transform);
    if (models.heads.size() != calibration->heads()) {
      throw ConfigError(fmt::format("{} expects {} distance heads, the models give {}", models.calibration.string(),
                                    calibration->heads(), models.heads.size()));
    }
  }

  SplitJobSummary summary;
  summary.files = files;
  summary.heading = ridge ? "ridge " + models.heading_model.string() : std::string("geometric");
  for (const char* name : {"extract", "heads", "calibrate"}) stage(summary, name);
  stage(summary, "extract").selected = o.stages.extract;
  stage(summary, "heads").selected = o.stages.heads;
  stage(summary, "calibrate").selected = o.stages.calibrate;
  const fs::path summary_path = sharded ? files.shard_summary : files.summary;
  // What an earlier run found, for the stages this one skips.
  nlohmann::json previous = nlohmann::json::object();
  if (file_exists(summary_path)) {
    std::ifstream in(summary_path);
    previous = nlohmann::json::parse(in, nullptr, false);
    if (!previous.is_object()) previous = nlohmann::json::object();
  }
  summary.total_pairs = previous.value("total_pairs", std::size_t{0});
  for (auto& st : summary.stages) {
    if (!st.selected) st.settings = previous_settings(previous, st.name);  // kept for later runs
  }
  auto write_summary = [&] {
    summary.seconds = seconds_since(job_start);
    formats::write_file_atomically(summary_path, summary.to_json());
  };

  // 1. Extraction (resumes its .partial files).
  if (o.stages.extract) {
    StageReport& st = stage(summary, "extract");
    const auto t0 = Clock::now();
    ExtractOptions e;
    e.data_root = o.data_root;
    e.split = o.split;
    e.manifest = o.manifest;
    e.image_root = o.image_root;
    e.checkpoint = models.backbone;
    e.out = sharded ? files.shard_features : files.features;
    if (!ridge) e.heading_out = sharded ? files.shard_heading : files.heading;
    e.geometric = models.geometric;
    e.image_size = models.image_size;
    e.num_shards = o.num_shards;
    e.shard_id = o.shard_id;
    e.flush_every = o.flush_every;
    e.resume = true;
    e.reuse = o.reuse;
    e.cache_mb = o.cache_mb;
    e.threads = models.threads;
    e.descriptor_threads = models.threads > 0 ? static_cast<unsigned>(models.threads) : 0u;  // 0: all cores
    e.log = o.log;
    e.progress = o.progress;
    e.progress_label = "rasr-pairuav extract";
    std::vector<fs::path> outputs = {e.out};
    if (e.heading_out) outputs.push_back(*e.heading_out);
    st.settings = {"pairs=" + (o.manifest ? absolute_text(*o.manifest) : absolute_text(o.data_root) + " split " + o.split),
                   "backbone=" + (model ? std::string("(in memory)") : absolute_text(models.backbone)),
                   "image_size=" + std::to_string(models.image_size), "heading=" + summary.heading,
                   fmt::format("shard={}/{}", o.shard_id, o.num_shards)};
    const auto before = previous_settings(previous, "extract");
    if (!before.empty() && before != st.settings) {
      std::string diff;
      for (std::size_t i = 0; i < st.settings.size(); ++i) {
        if (i >= before.size() || before[i] != st.settings[i]) {
          diff = fmt::format("{} before, {} now", i < before.size() ? before[i] : "(none)", st.settings[i]);
          break;
        }
      }
      throw ConfigError(fmt::format("{} holds an extraction made with other settings ({}): use another --out, or "
                                    "remove its features and heading files to start again",
                                    o.out.string(), diff));
    }
    if (up_to_date(outputs, {})) {
      st.note = "complete, skipped";
      say(o, "extract: " + e.out.string() + " is complete, skipped");
    } else {
      say(o, fmt::format("extract: {} -> {}{}", o.manifest ? o.manifest->string() : (o.data_root / o.split).string(),
                         e.out.string(), sharded ? fmt::format(" (shard {} of {})", o.shard_id, o.num_shards) : ""));
      const ExtractSummary x = extract(e, model);
      st.ran = true;
      summary.total_pairs = x.total_pairs;
      st.note = fmt::format("{} rows in the shard, {} already there, {} written ({} failed), {} encoder runs, {} cache "
                            "hits, {} direction passes",
                            x.shard_rows, x.already, x.written, x.failed, x.encoder_runs, x.encoder_cache_hits,
                            x.direction_runs);
      for (std::size_t i = 0; i < x.failed_indices.size() && i < kInvalidShown; ++i) {
        say(o, fmt::format("extract: pair manifest_index {} failed", x.failed_indices[i]));
      }
      if (x.failed_indices.size() > kInvalidShown) {
        say(o, fmt::format("extract: ... {} failed pairs in all", x.failed_indices.size()));
      }
    }
    st.seconds = seconds_since(t0);
    if (sharded) {
      std::size_t rows = 0;
      const auto invalid = invalid_rows_of(files.shard_features, rows);
      summary.rows = rows;
      summary.invalid_rows = invalid.size();
      summary.invalid.assign(invalid.begin(), invalid.begin() + std::min(invalid.size(), kInvalidShown));
      write_summary();
      return summary;
    }
  }

  // 2. The distance heads (and the ridge heading) over the feature table.
  if (o.stages.heads) {
    StageReport& st = stage(summary, "heads");
    const auto t0 = Clock::now();
    require_input(files.features, "run the extract stage first (or rasr-merge the extraction shards into it)");
    std::vector<fs::path> outputs = head_csvs;
    if (ridge) outputs.push_back(files.heading);
    std::vector<fs::path> inputs = models.heads;
    inputs.push_back(files.features);
    if (ridge) inputs.push_back(models.heading_model);
    for (const auto& h : models.heads) st.settings.push_back("head=" + absolute_text(h));
    st.settings.push_back("heading=" + summary.heading);
    if (previous_settings(previous, "heads") == st.settings && up_to_date(outputs, inputs)) {
      st.note = "complete, skipped";
      say(o, "heads: " + files.heads_dir.string() + " is up to date, skipped");
    } else {
      say(o, fmt::format("heads: {} heads over {}", models.heads.size(), files.features.string()));
      std::vector<io::DistanceHead> heads;
      for (const auto& h : models.heads) heads.push_back(io::load_distance_head(h));
      io::HeadRunOptions h;
      h.threads = models.threads > 0 ? static_cast<unsigned>(models.threads) : 0u;
      h.progress = o.progress;
      h.log = o.log;
      const auto report = io::run_heads(heads, {files.features}, files.heads_dir, h);
      st.note = fmt::format("{} rows", report.rows);
      if (ridge) {
        say(o, "heads: ridge heading " + models.heading_model.string());
        const auto m = heading::RidgeHeadingModel::from_json(io::read_json_file(models.heading_model),
                                                             models.heading_model.string());
        // Failed rows keep their place (training means), so the files stay aligned.
        io::predict_ridge_headings(m, files.features, files.heading, io::NonFinite::mean, 0, o.progress, o.log);
      }
      st.ran = true;
    }
    st.seconds = seconds_since(t0);
  }

  // 3. Calibration, refused while the table holds failed pairs (unless allowed).
  if (o.stages.calibrate) {
    StageReport& st = stage(summary, "calibrate");
    const auto t0 = Clock::now();
    require_input(files.features, "run the extract stage first (or rasr-merge the extraction shards into it)");
    require_input(files.heading, ridge ? "run the heads stage first"
                                       : "the extract stage writes it (or rasr-merge its shards into it)");
    for (const auto& h : head_csvs) require_input(h, "run the heads stage first");
    std::size_t rows = 0;
    auto invalid = invalid_rows_of(files.features, rows);
    // Valid rows can still lack a heading; they cannot be packaged as they are either.
    const auto no_heading = rows_without_heading(files.heading);
    for (const auto& r : no_heading) {
      const bool listed = std::any_of(invalid.begin(), invalid.end(),
                                      [&](const InvalidRow& i) { return i.manifest_index == r.manifest_index; });
      if (!listed) invalid.push_back(r);
    }
    std::sort(invalid.begin(), invalid.end(),
              [](const InvalidRow& a, const InvalidRow& b) { return a.manifest_index < b.manifest_index; });
    summary.rows = rows;
    summary.invalid_rows = invalid.size();
    summary.invalid.assign(invalid.begin(), invalid.begin() + std::min(invalid.size(), kInvalidShown));
    std::error_code ec;
    if (invalid.empty()) fs::remove(files.invalid_rows, ec);
    else write_invalid_rows(files.invalid_rows, invalid);
    for (std::size_t i = 0; i < invalid.size() && i < kInvalidShown; ++i) {
      say(o, fmt::format("invalid row: manifest_index {} ({}): {}", invalid[i].manifest_index, invalid[i].json_rel_path,
                         invalid[i].failure_reason));
    }
    if (!invalid.empty() && !o.allow_invalid) {
      st.note = fmt::format("refused: {} invalid rows", invalid.size());
      write_summary();
      throw InputError(fmt::format(
          "{} of {} pairs failed (first: manifest_index {}, {}: {}); all are listed in {}. A submission with "
          "guesses from zero features for them is worse than none: fix their images and extract again, or pass "
          "--allow-invalid to package them anyway",
          invalid.size(), rows, invalid.front().manifest_index, invalid.front().json_rel_path,
          invalid.front().failure_reason, files.invalid_rows.string()));
    }
    std::vector<fs::path> inputs = head_csvs;
    inputs.insert(inputs.end(), {files.heading, models.calibration, models.heading_transform});
    st.settings = {"calibration=" + absolute_text(models.calibration),
                   "heading_transform=" + absolute_text(models.heading_transform),
                   "allow_invalid=" + std::string(o.allow_invalid ? "yes" : "no"),
                   fmt::format("expected_counts={},{},{}", o.expected_rows ? std::to_string(*o.expected_rows) : "-",
                               o.expected_self_pairs ? std::to_string(*o.expected_self_pairs) : "-",
                               o.official_counts ? "official" : "none")};
    if (previous_settings(previous, "calibrate") == st.settings && up_to_date({files.result_txt, files.result_zip}, inputs)) {
      st.note = "complete, skipped";
      say(o, files.result_zip.string() + " is up to date, skipped");
      summary.self_pairs = previous.value("self_pairs", std::size_t{0});  // of the run that wrote it
    } else {
      say(o, "calibrate: " + files.result_zip.string());
      io::CalibrateFilesOptions c;
      c.head_csvs = head_csvs;
      c.heading_csv = files.heading;
      if (!no_heading.empty()) {
        // Pairs without a heading estimate are packaged with phi = 0 (--allow-invalid).
        c.heading_csv = o.out / "heading_packaged.csv";
        write_packaged_heading(files.heading, c.heading_csv);
      }
      c.out_dir = o.out;
      // The head files must match the table; a table of the official test split's size must also
      // hold its counts (io::expected_counts), unless other counts are given.
      c.expected_rows = o.expected_rows;
      c.expected_self_pairs = o.expected_self_pairs;
      c.official_counts = o.official_counts;
      if (!io::expected_counts(c, rows).rows) c.expected_rows = rows;
      else if (c.expected_rows && rows != *c.expected_rows) {
        throw InputError(fmt::format("{} has {} rows, expected {}", files.features.string(), rows, *c.expected_rows));
      }
      c.progress = o.progress;
      c.log = o.log;
      const auto report = io::calibrate_files(*calibration, c);
      summary.self_pairs = report.self_pairs;
      st.ran = true;
      st.note = fmt::format("{} rows, {} self-pairs{}", report.rows, report.self_pairs,
                            invalid.empty() ? "" : fmt::format(", {} invalid rows packaged (--allow-invalid)",
                                                               invalid.size()));
    }
    st.seconds = seconds_since(t0);
    if (!invalid.empty()) say(o, fmt::format("warning: {} invalid rows were packaged (--allow-invalid)", invalid.size()));
  }
  write_summary();
  return summary;
} catch (...) {
  rethrow_as_error("pipeline::run_split_job: " + o.out.string());
}

}  // namespace rasr::pipeline

// The split job's orchestration: one context, the three stages and what each hands the next.
#include "rasr/pipeline/split_job.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <system_error>

#include "rasr/backbone.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/heading/files.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/batch/run_heads.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/invalid_rows.hpp"
#include "rasr/io/output_file.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/pipeline/extract.hpp"
#include "split_job_freshness.hpp"

namespace rasr::pipeline {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kInvalidShown = 10;

using detail::absolute_text;
using detail::file_exists;
using detail::previous_settings;
using detail::require_input;
using detail::up_to_date;

void say(const SplitJobOptions& o, const std::string& text) {
  if (o.progress) io::log(o.log, LogLevel::info, "rasr-pairuav: " + text);
}

// Every file resolved and checked, as the navigator resolves its models.
SplitJobModels resolve_models(SplitJobModels m, bool need_backbone) {
  static_cast<io::ModelBundle&>(m) = io::resolve_model_bundle(m, need_backbone);
  if (m.image_size < 16) throw ConfigError("image_size must be >= 16, got " + std::to_string(m.image_size));
  return m;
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

// What the stages of one run share: the options, the models and files resolved once, what an
// earlier run recorded (summary.json) and the summary this run builds.
struct SplitJob {
  SplitJob(const SplitJobOptions& options, const backbone::Mast3r* in_memory, Clock::time_point t0)
      : o(options),
        model(in_memory),
        start(t0),
        sharded(options.num_shards > 1),
        models(resolve_models(options.models, options.stages.extract && !in_memory)),
        ridge(!models.heading_model.empty()),
        files(split_job_files(options.out, options.num_shards, options.shard_id)) {}

  const SplitJobOptions& o;
  const backbone::Mast3r* model;  // in memory, or null: loaded from models.backbone
  Clock::time_point start;
  bool sharded;
  SplitJobModels models;
  bool ridge;  // the heading from the ridge model (heads stage), else geometric (extract stage)
  SplitJobFiles files;
  std::vector<fs::path> head_csvs;
  std::optional<Calibration> calibration;
  fs::path summary_path;
  nlohmann::json previous;
  SplitJobSummary summary;

  void write_summary() {
    summary.seconds = seconds_since(start);
    summary.peak_rss_bytes = io::peak_rss_bytes();
    io::write_file(summary_path, summary.to_json());
  }
};

// The options checked, the models resolved (a missing head or checkpoint fails before hours of
// extraction) and what an earlier run found, for the stages this one skips.
SplitJob open_job(const SplitJobOptions& o, const backbone::Mast3r* model) {
  const auto start = Clock::now();
  if (o.out.empty()) throw InvalidArgument("pipeline::run_split_job: no output folder given (--out)");
  const bool sharded = o.num_shards > 1;
  if (sharded && (o.stages.heads || o.stages.calibrate)) {
    throw InvalidArgument(fmt::format(
        "--num-shards {} runs the extract stage of one shard only (--stage extract), not \"{}\": merge the shards with "
        "rasr-merge, then run --stage heads,calibrate",
        o.num_shards, o.stages.to_string()));
  }
  if (!o.stages.extract && !o.stages.heads && !o.stages.calibrate) throw InvalidArgument("no stage selected");
  SplitJob job(o, model, start);
  for (const auto& h : job.models.heads) job.head_csvs.push_back(job.files.heads_dir / io::head_output_file(io::head_name(h)));
  if (o.stages.calibrate || o.stages.heads) {
    job.calibration = io::load_calibration(job.models.calibration, job.models.heading_transform);
    if (job.models.heads.size() != job.calibration->heads()) {
      throw ConfigError(fmt::format("{} expects {} distance heads, the models give {}", job.models.calibration.string(),
                                    job.calibration->heads(), job.models.heads.size()));
    }
  }

  SplitJobSummary& summary = job.summary;
  summary.files = job.files;
  summary.heading = job.ridge ? "ridge " + job.models.heading_model.string() : std::string("geometric");
  for (const char* name : {"extract", "heads", "calibrate"}) stage(summary, name);
  stage(summary, "extract").selected = o.stages.extract;
  stage(summary, "heads").selected = o.stages.heads;
  stage(summary, "calibrate").selected = o.stages.calibrate;
  job.summary_path = sharded ? job.files.shard_summary : job.files.summary;
  job.previous = nlohmann::json::object();
  if (file_exists(job.summary_path)) {
    // The last run's own record: unreadable or damaged, it is started afresh (it is rewritten).
    try {
      job.previous = formats::parse_json<InputError>(
          formats::read_input_file(job.summary_path, formats::kMaxJsonBytes), job.summary_path.string());
    } catch (const Error&) {
      job.previous = nlohmann::json::object();
    }
    if (!job.previous.is_object()) job.previous = nlohmann::json::object();
  }
  summary.total_pairs = job.previous.value("total_pairs", std::size_t{0});
  for (auto& st : summary.stages) {
    if (!st.selected) st.settings = previous_settings(job.previous, st.name);  // kept for later runs
  }
  return job;
}

ExtractOptions extract_options(const SplitJob& job) {
  const SplitJobOptions& o = job.o;
  ExtractOptions e;
  e.data_root = o.data_root;
  e.split = o.split;
  e.manifest = o.manifest;
  e.image_root = o.image_root;
  e.checkpoint = job.models.backbone;
  e.backbone = job.models.backbone_options;
  e.out = job.sharded ? job.files.shard_features : job.files.features;
  if (!job.ridge) e.heading_out = job.sharded ? job.files.shard_heading : job.files.heading;
  e.geometric = job.models.geometric;
  e.image_size = job.models.image_size;
  e.num_shards = o.num_shards;
  e.shard_id = o.shard_id;
  e.flush_every = o.flush_every;
  e.resume = true;
  e.reuse = o.reuse;
  e.cache_mb = o.cache_mb;
  e.threads = job.models.threads;
  e.descriptor_threads = job.models.threads > 0 ? static_cast<unsigned>(job.models.threads) : 0u;  // 0: all cores
  e.log = o.log;
  e.progress = o.progress;
  e.progress_label = "rasr-pairuav extract";
  return e;
}

// Bits differ between precisions and convolution routes: part of what an extraction was made with.
std::string backbone_setting(const backbone::Options& b) {
  return fmt::format("precision={} dpt_conv={}", backbone::to_string(b.precision), backbone::dpt_conv_name(b.dpt_winograd_tile));
}

// An extraction resumes only with the settings it was started with.
void require_same_extraction(const SplitJob& job, const std::vector<std::string>& now) {
  const auto before = previous_settings(job.previous, "extract");
  if (before.empty() || before == now) return;
  std::string diff;
  for (std::size_t i = 0; i < now.size(); ++i) {
    if (i >= before.size() || before[i] != now[i]) {
      diff = fmt::format("{} before, {} now", i < before.size() ? before[i] : "(none)", now[i]);
      break;
    }
  }
  throw ConfigError(fmt::format("{} holds an extraction made with other settings ({}): use another --out, or "
                                "remove its features and heading files to start again",
                                job.o.out.string(), diff));
}

// 1. Extraction (resumes its .partial files).
void extract_stage(SplitJob& job, StageReport& st) {
  const SplitJobOptions& o = job.o;
  const ExtractOptions e = extract_options(job);
  std::vector<fs::path> outputs = {e.out};
  if (e.heading_out) outputs.push_back(*e.heading_out);
  st.settings = {"pairs=" + (o.manifest ? absolute_text(*o.manifest) : absolute_text(o.data_root) + " split " + o.split),
                 "backbone=" + (job.model ? std::string("(in memory)") : absolute_text(job.models.backbone)),
                 "image_size=" + std::to_string(job.models.image_size), "heading=" + job.summary.heading,
                 backbone_setting(job.model ? backbone::Options{job.model->config().precision,
                                                                job.model->config().dpt_winograd_tile}
                                            : e.backbone),
                 fmt::format("shard={}/{}", o.shard_id, o.num_shards)};
  require_same_extraction(job, st.settings);
  if (up_to_date(outputs, {})) {
    st.note = "complete, skipped";
    say(o, "extract: " + e.out.string() + " is complete, skipped");
    return;
  }
  say(o, fmt::format("extract: {} -> {}{}", o.manifest ? o.manifest->string() : (o.data_root / o.split).string(),
                     e.out.string(), job.sharded ? fmt::format(" (shard {} of {})", o.shard_id, o.num_shards) : ""));
  const ExtractSummary x = extract(e, job.model);
  st.ran = true;
  job.summary.total_pairs = x.total_pairs;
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

// A shard's run ends with its extraction: its rows and failed pairs go to its summary.
void record_shard(SplitJob& job) {
  std::size_t rows = 0;
  const auto invalid = io::invalid_rows_of(job.files.shard_features, rows);
  job.summary.rows = rows;
  job.summary.invalid_rows = invalid.size();
  job.summary.invalid.assign(invalid.begin(), invalid.begin() + std::min(invalid.size(), kInvalidShown));
}

// 2. The distance heads (and the ridge heading) over the feature table.
void heads_stage(SplitJob& job, StageReport& st) {
  const SplitJobOptions& o = job.o;
  const SplitJobModels& models = job.models;
  const SplitJobFiles& files = job.files;
  require_input(files.features, "run the extract stage first (or rasr-merge the extraction shards into it)");
  std::vector<fs::path> outputs = job.head_csvs;
  if (job.ridge) outputs.push_back(files.heading);
  std::vector<fs::path> inputs = models.heads;
  inputs.push_back(files.features);
  if (job.ridge) inputs.push_back(models.heading_model);
  for (const auto& h : models.heads) st.settings.push_back("head=" + absolute_text(h));
  st.settings.push_back("heading=" + job.summary.heading);
  if (previous_settings(job.previous, "heads") == st.settings && up_to_date(outputs, inputs)) {
    st.note = "complete, skipped";
    say(o, "heads: " + files.heads_dir.string() + " is up to date, skipped");
    return;
  }
  say(o, fmt::format("heads: {} heads over {}", models.heads.size(), files.features.string()));
  std::vector<io::DistanceHead> heads;
  for (const auto& h : models.heads) heads.push_back(io::load_distance_head(h));
  batch::HeadRunOptions h;
  h.threads = models.threads > 0 ? static_cast<unsigned>(models.threads) : 0u;
  h.log = o.log;
  h.progress = o.progress;
  const auto report = batch::run_heads(heads, {files.features}, files.heads_dir, h);
  st.note = fmt::format("{} rows", report.rows);
  if (job.ridge) {
    say(o, "heads: ridge heading " + models.heading_model.string());
    const auto m = io::load_ridge_heading_model(models.heading_model);
    // Failed rows keep their place (training means), so the files stay aligned.
    heading::predict_ridge_headings(m, files.features, files.heading, heading::NonFinite::mean, 0, o.progress, o.log);
  }
  st.ran = true;
}

// The rows that cannot be packaged as they are: `invalid` (the table's failed pairs) with the
// valid rows that still lack a heading, by manifest_index. They are listed in invalid_rows.csv
// (removed when there are none) and in the summary.
void record_invalid(SplitJob& job, std::vector<InvalidRow>& invalid, const std::vector<InvalidRow>& no_heading) {
  for (const auto& r : no_heading) {
    const bool listed = std::any_of(invalid.begin(), invalid.end(),
                                    [&](const InvalidRow& i) { return i.manifest_index == r.manifest_index; });
    if (!listed) invalid.push_back(r);
  }
  std::sort(invalid.begin(), invalid.end(),
            [](const InvalidRow& a, const InvalidRow& b) { return a.manifest_index < b.manifest_index; });
  job.summary.invalid_rows = invalid.size();
  job.summary.invalid.assign(invalid.begin(), invalid.begin() + std::min(invalid.size(), kInvalidShown));
  std::error_code ec;
  if (invalid.empty()) fs::remove(job.files.invalid_rows, ec);
  else io::write_invalid_rows(job.files.invalid_rows, invalid);
  for (std::size_t i = 0; i < invalid.size() && i < kInvalidShown; ++i) {
    say(job.o, fmt::format("invalid row: manifest_index {} ({}): {}", invalid[i].manifest_index,
                           invalid[i].json_rel_path, invalid[i].failure_reason));
  }
}

// rasr-calibrate's options for the job's files. The head files must match the table; a table
// of the official test split's size must also hold its counts (batch::expected_counts), unless
// other counts are given.
batch::CalibrateFilesOptions calibrate_options(const SplitJob& job, bool packaged_heading, std::size_t rows) {
  const SplitJobOptions& o = job.o;
  batch::CalibrateFilesOptions c;
  c.head_csvs = job.head_csvs;
  c.heading_csv = job.files.heading;
  if (packaged_heading) {
    // Pairs without a heading estimate are packaged with phi = 0 (--allow-invalid).
    c.heading_csv = o.out / "heading_packaged.csv";
    io::write_packaged_heading_predictions(job.files.heading, c.heading_csv);
  }
  c.out_dir = o.out;
  c.expected_rows = o.expected_rows;
  c.expected_self_pairs = o.expected_self_pairs;
  c.official_counts = o.official_counts;
  if (!batch::expected_counts(c, rows).rows) c.expected_rows = rows;
  else if (c.expected_rows && rows != *c.expected_rows) {
    throw InputError(fmt::format("{} has {} rows, expected {}", job.files.features.string(), rows, *c.expected_rows));
  }
  c.progress = o.progress;
  c.log = o.log;
  return c;
}

// 3. Calibration, refused while the table holds failed pairs (unless allowed).
void calibrate_stage(SplitJob& job, StageReport& st) {
  const SplitJobOptions& o = job.o;
  const SplitJobModels& models = job.models;
  const SplitJobFiles& files = job.files;
  require_input(files.features, "run the extract stage first (or rasr-merge the extraction shards into it)");
  require_input(files.heading, job.ridge ? "run the heads stage first"
                                         : "the extract stage writes it (or rasr-merge its shards into it)");
  for (const auto& h : job.head_csvs) require_input(h, "run the heads stage first");
  std::size_t rows = 0;
  auto invalid = io::invalid_rows_of(files.features, rows);
  const auto no_heading = io::rows_without_heading(files.heading);
  job.summary.rows = rows;
  record_invalid(job, invalid, no_heading);
  if (!invalid.empty() && !o.allow_invalid) {
    st.note = fmt::format("refused: {} invalid rows", invalid.size());
    job.write_summary();
    throw InputError(fmt::format(
        "{} of {} pairs failed (first: manifest_index {}, {}: {}); all are listed in {}. A submission with "
        "guesses from zero features for them is worse than none: fix their images and extract again, or pass "
        "--allow-invalid to package them anyway",
        invalid.size(), rows, invalid.front().manifest_index, invalid.front().json_rel_path,
        invalid.front().failure_reason, files.invalid_rows.string()));
  }
  std::vector<fs::path> inputs = job.head_csvs;
  inputs.insert(inputs.end(), {files.heading, models.calibration, models.heading_transform});
  st.settings = {"calibration=" + absolute_text(models.calibration),
                 "heading_transform=" + absolute_text(models.heading_transform),
                 "allow_invalid=" + std::string(o.allow_invalid ? "yes" : "no"),
                 fmt::format("expected_counts={},{},{}", o.expected_rows ? std::to_string(*o.expected_rows) : "-",
                             o.expected_self_pairs ? std::to_string(*o.expected_self_pairs) : "-",
                             o.official_counts ? "official" : "none")};
  if (previous_settings(job.previous, "calibrate") == st.settings &&
      up_to_date({files.result_txt, files.result_zip}, inputs)) {
    st.note = "complete, skipped";
    say(o, files.result_zip.string() + " is up to date, skipped");
    job.summary.self_pairs = job.previous.value("self_pairs", std::size_t{0});  // of the run that wrote it
  } else {
    say(o, "calibrate: " + files.result_zip.string());
    const auto report = batch::calibrate_files(*job.calibration, calibrate_options(job, !no_heading.empty(), rows));
    job.summary.self_pairs = report.self_pairs;
    st.ran = true;
    st.note = fmt::format("{} rows, {} self-pairs{}", report.rows, report.self_pairs,
                          invalid.empty() ? "" : fmt::format(", {} invalid rows packaged (--allow-invalid)",
                                                             invalid.size()));
  }
  if (!invalid.empty()) say(o, fmt::format("warning: {} invalid rows were packaged (--allow-invalid)", invalid.size()));
}

// Runs one stage and records its wall time in its report.
template <class Stage>
void run_stage(SplitJob& job, const char* name, const Stage& body) {
  StageReport& st = stage(job.summary, name);
  const auto t0 = Clock::now();
  body(job, st);
  st.seconds = seconds_since(t0);
}

}  // namespace

// A dependency's exception leaves as a rasr::DependencyError naming the job folder.
SplitJobSummary run_split_job(const SplitJobOptions& o, const backbone::Mast3r* model) try {
  SplitJob job = open_job(o, model);
  if (o.stages.extract) {
    run_stage(job, "extract", extract_stage);
    if (job.sharded) {
      record_shard(job);
      job.write_summary();
      return job.summary;
    }
  }
  if (o.stages.heads) run_stage(job, "heads", heads_stage);
  if (o.stages.calibrate) run_stage(job, "calibrate", calibrate_stage);
  job.write_summary();
  return job.summary;
} catch (...) {
  rethrow_as_error("pipeline::run_split_job: " + o.out.string());
}

}  // namespace rasr::pipeline

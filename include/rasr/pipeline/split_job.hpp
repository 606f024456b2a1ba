#pragma once
// The split job: a PairUAV split (or a manifest CSV) to the challenge submission, in stages,
// each of which a rerun skips when its output is complete (what rasr-pairuav runs).
//
//   rasr::pipeline::SplitJobOptions o;
//   o.data_root = "/data/uavm";  o.split = "test";
//   o.models.models_dir = "models/";   // MASt3R checkpoint + distance_head_{a,b,c,d}.pt
//   o.out = "out/";
//   rasr::pipeline::SplitJobSummary s = rasr::pipeline::run_split_job(o);   // out/result.zip
//
// Stages and the files they leave in `out` (see split_job_files()):
//   extract    rasr::pipeline::extract: features.csv and, with the geometric heading,
//              heading_predictions.csv. Resumes an interrupted run (its .partial files).
//              With num_shards > 1 it writes shards/features_<I>.csv (and
//              shards/heading_predictions_<I>.csv, shards/summary_<I>.json) instead; join them
//              with rasr-merge into features.csv / heading_predictions.csv.
//   heads      the distance heads over features.csv: heads/distance_head_<name>.csv; with a
//              ridge heading model also heading_predictions.csv (rasr-heading predict
//              --non-finite mean, so rows stay aligned).
//   calibrate  rasr::batch::calibrate_files: distance_col.csv, heading_col.csv, result.txt,
//              result.zip. Refused while features.csv holds invalid rows (failed pairs: they
//              would be packaged as guesses from zero features) unless allow_invalid is set;
//              the rows are listed in invalid_rows.csv either way. Rows without a finite
//              heading estimate count as invalid too; when allowed they are packaged with
//              phi = 0 (through heading_packaged.csv, a copy with those cells set to 0).
// Every run writes summary.json (rows, self-pairs, invalid rows, seconds per stage).
//
// Models are found as rasr::Navigator finds them (rasr::io::resolve_model_bundle): the
// MASt3R checkpoint and the heads in models_dir, the calibration and heading transform there
// or the bundled release defaults; heading_model (never a file's presence) selects the ridge
// heading, else the heading is geometric.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/io/invalid_rows.hpp"
#include "rasr/io/model_bundle.hpp"
#include "rasr/log.hpp"

namespace rasr::pipeline {

// Which stages to run: a set of flags, parsed from "extract,heads,calibrate" or "all".
struct SplitStages {
  bool extract = true, heads = true, calibrate = true;
  // Throws rasr::InvalidArgument naming an unknown stage.
  static SplitStages parse(const std::string& text);
  std::string to_string() const;
};

// The models of a split job: its files (models_dir, or explicit backbone / heads / calibration /
// heading_model) and how the extraction runs them.
struct SplitJobModels : io::ModelBundle {
  heading::GeometricOptions geometric;  // the geometric heading's options
  int image_size = 512;                 // long side after preprocessing (MASt3R 512)
  int threads = 0;                      // 0: available CPUs
  backbone::Options backbone_options;   // fp32/bf16, the DPT heads' Winograd tile
};

struct SplitJobOptions {
  // The pairs: <data_root>/<split> walked as rasr-extract does, or a manifest CSV.
  std::filesystem::path data_root;
  std::string split = "test";
  std::optional<std::filesystem::path> manifest;
  std::optional<std::filesystem::path> image_root;

  SplitJobModels models;
  std::filesystem::path out;
  SplitStages stages;
  long long num_shards = 1, shard_id = 0;  // > 1: extraction of one shard only

  std::size_t cache_mb = 2048;   // encoder cache bound
  bool reuse = true;             // encoder cache + symmetric reuse (bit-identical either way)
  std::size_t flush_every = 100; // rows per block written (a kill loses at most one block)
  bool allow_invalid = false;    // package failed pairs anyway (reported in the summary)
  std::optional<std::size_t> expected_rows;        // checked by the calibration when set
  std::optional<std::size_t> expected_self_pairs;  // checked by the calibration when set
  // With neither set, a table recognised as the official test split (1,000,000 rows or more:
  // rasr::batch::kOfficialRecognitionRows) must hold its 2,773,116 rows and 51,354 self-pairs.
  bool official_counts = true;
  bool progress = true;
  LogSink log;                   // stage lines and progress; empty: rasr::io::log_sink()
};

// The files of a job folder.
struct SplitJobFiles {
  std::filesystem::path features, heading, heads_dir, result_txt, result_zip, summary, invalid_rows;
  std::filesystem::path shard_features, shard_heading, shard_summary;  // of shard `shard_id`
};
SplitJobFiles split_job_files(const std::filesystem::path& out, long long num_shards = 1, long long shard_id = 0);

struct StageReport {
  std::string name;
  bool ran = false;      // false: selected but its output was complete, or not selected
  bool selected = false;
  double seconds = 0;
  std::string note;      // e.g. "complete, skipped" or "2 of 30 rows resumed"
  // What the stage's outputs were made from (models, sizes, data). A rerun with other settings
  // redoes heads and calibrate, and refuses to continue an extraction made with others.
  std::vector<std::string> settings;
};

using InvalidRow = io::InvalidRow;

struct SplitJobSummary {
  std::size_t total_pairs = 0;  // in the split or manifest (when extraction ran or was checked)
  std::size_t rows = 0;         // rows of the feature table (of the shard, for a shard run)
  std::size_t self_pairs = 0;   // from the calibration
  std::size_t invalid_rows = 0;
  std::vector<InvalidRow> invalid;  // the first few, for reports
  std::string heading;              // "geometric" or "ridge <file>"
  std::vector<StageReport> stages;  // extract, heads, calibrate
  SplitJobFiles files;
  double seconds = 0;
  std::size_t peak_rss_bytes = 0;  // the process's, when the summary was written

  std::string to_json() const;
};

// Runs the selected stages. `model`, when given, is used instead of loading the backbone.
// Throws rasr::Error subclasses with the file / row concerned; a failed stage leaves the
// outputs of the earlier ones in place, so a rerun continues from there.
SplitJobSummary run_split_job(const SplitJobOptions& options, const backbone::Mast3r* model = nullptr);

}  // namespace rasr::pipeline

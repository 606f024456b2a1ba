#pragma once
// The file form of the per-pair command calibration (what rasr-calibrate runs): aligned head CSVs
// and a heading CSV in, distance_col.csv, heading_col.csv, result.txt and result.zip out, with the
// released reference's formats (%.9f distances, %.6f headings, CRLF CSV lines, "%.6f %.6f"
// result lines, self-pairs "0.000000 0.000000"). Inputs are streamed row by row.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/calibration.hpp"
#include "rasr/log.hpp"
#include "rasr/formats/zip_writer.hpp"  // write_single_file_zip

namespace rasr::batch {

// PairUAV's official test split, as the release's packager checks it by default.
inline constexpr std::size_t kOfficialTestRows = 2'773'116;
inline constexpr std::size_t kOfficialTestSelfPairs = 51'354;
// The official test split is recognised by its size: inputs of at least this many rows are taken
// for it (no other set that gets packaged is near it: PairUAV's calibration set has 367,416 pairs,
// the diagnostic set 14,856), so a test submission that lost shards or rows is still caught.
inline constexpr std::size_t kOfficialRecognitionRows = 1'000'000;

struct CalibrateFilesOptions {
  std::vector<std::filesystem::path> head_csvs;  // one per head, in the config's head order
  std::filesystem::path heading_csv;
  std::filesystem::path out_dir;
  std::string value_column = "range_pred";
  std::string heading_column = "heading_pred";
  std::optional<std::size_t> expected_rows;        // checked when set
  std::optional<std::size_t> expected_self_pairs;  // checked when set (the test set has 51,354)
  // With neither count set: inputs recognised as the official test split (kOfficialRecognitionRows)
  // must hold its 2,773,116 rows and 51,354 self-pairs. false: no default counts
  // (--no-expected-counts).
  bool official_counts = true;
  bool write_zip = true;
  bool progress = true;  // rate lines to `log` (see rasr::io::Progress)
  LogSink log;           // empty: rasr::io::log_sink(), the process default
};

struct CalibrateFilesReport {
  std::size_t rows = 0;
  std::size_t self_pairs = 0;
  std::filesystem::path distance_csv, heading_csv, result_txt, result_zip;
  double seconds = 0;
};

// The counts a run of `rows` rows is held to (see CalibrateFilesOptions::official_counts).
struct ExpectedCounts {
  std::optional<std::size_t> rows, self_pairs;
  bool official = false;  // the official test split's, by recognition
};
ExpectedCounts expected_counts(const CalibrateFilesOptions& options, std::size_t rows);

// Throws rasr::InputError naming the file and row on misaligned or unparsable input; on any error
// no output file is created or replaced.
CalibrateFilesReport calibrate_files(const Calibration& calibration, const CalibrateFilesOptions& options);

}  // namespace rasr::batch

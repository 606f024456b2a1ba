#pragma once
// Deprecated: this header moved to rasr/batch/calibrate_files.hpp, and its names from rasr::io to
// rasr::batch (the batch engines' component, rasr::batch, which the tools link). This forward and
// the names below stay for one release so that embedding code keeps building; include the new
// path and link rasr::batch. A note, not a warning (a -Werror build keeps building); renamed
// names carry [[deprecated]].
#pragma message("rasr/io/calibrate_files.hpp is deprecated: include rasr/batch/calibrate_files.hpp (namespace rasr::batch)")
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/result_txt.hpp"  // format_result_line, io's again

namespace rasr::io {
using CalibrateFilesOptions [[deprecated("use rasr::batch::CalibrateFilesOptions")]] = batch::CalibrateFilesOptions;
using CalibrateFilesReport [[deprecated("use rasr::batch::CalibrateFilesReport")]] = batch::CalibrateFilesReport;
using ExpectedCounts [[deprecated("use rasr::batch::ExpectedCounts")]] = batch::ExpectedCounts;
inline constexpr std::size_t kOfficialTestRows = batch::kOfficialTestRows;
inline constexpr std::size_t kOfficialTestSelfPairs = batch::kOfficialTestSelfPairs;
inline constexpr std::size_t kOfficialRecognitionRows = batch::kOfficialRecognitionRows;

[[deprecated("use rasr::batch::expected_counts")]] inline batch::ExpectedCounts expected_counts(const batch::CalibrateFilesOptions& options, std::size_t rows) {
  return batch::expected_counts(options, rows);
}
[[deprecated("use rasr::batch::calibrate_files")]] inline batch::CalibrateFilesReport calibrate_files(const Calibration& calibration, const batch::CalibrateFilesOptions& options) {
  return batch::calibrate_files(calibration, options);
}
}  // namespace rasr::io

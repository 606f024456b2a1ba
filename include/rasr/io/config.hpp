#pragma once
// The released RASR configuration files: lastmeter_config.json (stacker + regime calibrator) and
// heading_transform.json. Loading validates everything; errors name the file and the JSON path,
// e.g. "lastmeter_config.json: /stacker_candidate/weights/3: sums to 0.9, not 1".
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/calibration.hpp"
#include "rasr/io/paths.hpp"  // also finds an installed package's bundled models

namespace rasr::io {

struct CalibrationConfig {
  ConvexStacker<double> stacker;
  RegimeCalibrator<double> regimes;
  std::vector<std::string> head_names;  // may be empty
  std::string mode = "bucket_sign_stdseg_snap";
  std::string stacker_name;             // stacker_candidate.name, informational
  DecoderChoice decoder;                // "decoder" (rasr/decoder.hpp); absent: the released snaps
  nlohmann::json metadata = nlohmann::json::object();  // other top-level keys, kept on save
};

// From parsed JSON; `source` names the file in error messages.
CalibrationConfig parse_calibration_config(const nlohmann::json& json, const std::string& source);
HeadingTransform<double> parse_heading_transform(const nlohmann::json& json, const std::string& source);

CalibrationConfig load_calibration_config(const std::filesystem::path& path);
HeadingTransform<double> load_heading_transform(const std::filesystem::path& path);

// Both files at once, checked against each other.
Calibration load_calibration(const std::filesystem::path& config, const std::filesystem::path& heading_transform);
// The bundled released artifacts (rasr::io::release_dir()).
Calibration load_release_calibration();

// In the released format, so the Python reference and rasr-calibrate read them unchanged.
nlohmann::json to_json(const CalibrationConfig& config);
nlohmann::json to_json(const HeadingTransform<double>& transform);
void save_calibration_config(const std::filesystem::path& path, const CalibrationConfig& config);
void save_heading_transform(const std::filesystem::path& path, const HeadingTransform<double>& transform,
                            const nlohmann::json& metadata = nlohmann::json::object());

// Reads a JSON file; a parse error names the file and the byte offset.
nlohmann::json read_json_file(const std::filesystem::path& path);
// JSON text already read; `source` names it in the rasr::ConfigError of any parse failure
// (syntax, or a number too large for a double).
nlohmann::json parse_json_text(std::string_view text, const std::string& source);

}  // namespace rasr::io

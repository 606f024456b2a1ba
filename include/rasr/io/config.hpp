#pragma once
// The released RASR configuration files: lastmeter_config.json (stacker + regime calibrator, and
// its optional "decoder" entry), heading_transform.json and the ridge heading baseline's model.
// All of the method's JSON is read and written here; the core's types hold no JSON. Loading
// validates everything; errors name the file and the JSON path, e.g.
// "lastmeter_config.json: /stacker_candidate/weights/3: sums to 0.9, not 1".
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/calibration.hpp"
#include "rasr/decoder.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/intervals.hpp"
#include "rasr/io/paths.hpp"  // also finds an installed package's bundled models

namespace rasr::io {

struct CalibrationConfig {
  ConvexStacker<double> stacker;
  RegimeCalibrator<double> regimes;
  std::vector<std::string> head_names;  // may be empty
  std::string mode = "bucket_sign_stdseg_snap";
  std::string stacker_name;             // stacker_candidate.name, informational
  DecoderChoice decoder;                // "decoder" (rasr/decoder.hpp); absent: the released snaps
  // "intervals" (rasr/intervals.hpp), written by rasr-fit --coverage; absent (the release's
  // file): commands carry no intervals and are otherwise the same.
  std::optional<CommandIntervals> intervals;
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

// The "decoder" entry of lastmeter_config.json. `where` is e.g. "lastmeter_config.json: /decoder".
// Unknown keys are errors (a typo must not silently give the released behaviour).
DecoderChoice parse_decoder(const nlohmann::json& json, const std::string& where);
// The "intervals" entry: {"method": "split_conformal", "coverage", "min_rows", "global",
// "buckets": [{"bucket", <bounds>}...], "regimes": [{"bucket", "sign": "pos"|"neg", "segment":
// n|null, <bounds>}...]}, <bounds> = "distance_m": [lo, hi], "heading_deg": [lo, hi], "rows".
CommandIntervals parse_intervals(const nlohmann::json& json, const std::string& where, std::size_t buckets);
nlohmann::json to_json(const CommandIntervals& intervals);
nlohmann::json to_json(const DecoderChoice& choice);
nlohmann::json to_json(const ProtocolDecoder<double>& decoder);

// The ridge heading baseline's file, in the release's JSON layout (model_type
// "public_heading_ridge_sincos"); keys it does not know are kept in metadata_json and written
// back. Throws rasr::ConfigError naming `source` and the key.
heading::RidgeHeadingModel parse_ridge_heading_model(const nlohmann::json& json, const std::string& source);
heading::RidgeHeadingModel load_ridge_heading_model(const std::filesystem::path& path);
nlohmann::json to_json(const heading::RidgeHeadingModel& model);
void save_ridge_heading_model(const std::filesystem::path& path, const heading::RidgeHeadingModel& model);

// Reads a JSON file; a parse error names the file and the byte offset.
nlohmann::json read_json_file(const std::filesystem::path& path);
// JSON text already read; `source` names it in the rasr::ConfigError of any parse failure
// (syntax, or a number too large for a double).
nlohmann::json parse_json_text(std::string_view text, const std::string& source);

}  // namespace rasr::io

#pragma once
// The pair table: one row per ordered pair (a = current view, b = goal view), as rasr-extract
// writes it (the reference's feature table, CRLF lines, Python csv quoting and float repr). This
// header owns its column names, their order and their roles; every reader and writer of
// per-pair files takes them from here (manifests, feature tables, head and heading outputs, the
// calibration's inputs and outputs, head training):
//
//   manifest_index scene_id pair_id json_rel_path image_a image_b   metadata: identify the pair;
//                                                                   copied into every output
//   heading_num range_num                                           labels (empty on the test split)
//   is_valid failure_reason pair_wall_seconds                       status: the extraction's
//                                                                   bookkeeping, never a feature
//   the descriptor's 422 values (rasr::descriptor::feature_names()) features
//
// non_feature_columns() is the release's configs/heads.yaml metadata_columns: the eleven above
// plus range_true and heading_true (label names of some tables).
//
// heading_predictions.csv (rasr/io/heading_predictions.hpp) carries the metadata columns, then
// heading_column(); the geometric heading's tables (rasr-extract --heading-out, rasr-pairuav
// without --heading-model, rasr-heading geometric) then distance_geo_column(), the pose fit's
// signed geometric distance (rasr/heading_estimators.hpp), which rasr-fit's Table 1 rows read.
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace rasr::io {

const std::vector<std::string>& pair_metadata_columns();  // 6
const std::vector<std::string>& pair_label_columns();     // 2
const std::vector<std::string>& pair_status_columns();    // 3
// Metadata, labels, status: the columns before the features, in this order (11).
const std::vector<std::string>& pair_leading_columns();
// Never features: pair_leading_columns() + range_true, heading_true (13).
const std::vector<std::string>& non_feature_columns();
const std::string& heading_column();       // "heading_pred": phi, degrees
const std::string& distance_geo_column();  // "distance_geo": metres, signed, uncalibrated

// The is_valid flag as the reference reads it: "1", "true", "yes" in any case, surrounding ASCII
// whitespace ignored (str.strip().lower()). Everything that reads is_valid uses this.
bool is_valid_flag(std::string_view text) noexcept;

// One row of the pair table.
struct PairRow {
  std::size_t manifest_index = 0;
  std::string scene_id, pair_id, json_rel_path, image_a, image_b;
  double heading_num = std::numeric_limits<double>::quiet_NaN();
  double range_num = std::numeric_limits<double>::quiet_NaN();
  bool is_valid = false;
  std::string failure_reason;
  double pair_wall_seconds = 0.0;
  std::vector<double> features;  // empty for a failed pair: its feature cells stay empty
};

// The header line: pair_leading_columns(), then the feature names; CRLF.
std::string feature_table_header(const std::vector<std::string>& feature_names);
// One line with `feature_count` feature cells (numbers as Python's repr, NaN labels "nan",
// is_valid True/False). Lines end in CRLF, as the reference's csv module writes them, so tables
// are byte-comparable.
std::string feature_table_line(const PairRow& row, std::size_t feature_count);

// The feature columns training reads from a table with `header`: the descriptor's 422 names
// when the table holds descriptor columns (every one required, in descriptor order), else every
// column that is not in non_feature_columns() (tables of other features, e.g. rasr-synth's). Never
// a status column, so timings and failure reasons cannot reach a head. Throws rasr::InputError
// naming `where` and the first missing descriptor columns.
std::vector<std::string> training_feature_columns(const std::vector<std::string>& header, const std::string& where);

}  // namespace rasr::io

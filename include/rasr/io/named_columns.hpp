#pragma once
// Columns of a CSV table picked by name, and their cells parsed: where the readers of rasr::heading
// (feature tables for the ridge baseline) and rasr::fit (labelled tables, split-job folders) find
// their columns and turn cells into numbers.
// - Column: one column of a CsvReader; its cell of the current row as text, a number or a finite
//   number, every error naming the file, row and column.
// - JoinedReaders: the files of one table side by side, advanced together, their key cells
//   (manifest_index) checked to agree row by row.
// - FeatureColumns: named feature columns (or every column not excluded), an optional target and
//   the metadata columns present, with a rule for non-finite feature cells.
// - feature_cell / float_feature_cell: the one parser of a feature cell; the distance heads' table
//   reader (feature_table.hpp) and the training table go through float_feature_cell too.
#include <cmath>
#include <cstddef>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/io/csv.hpp"

namespace rasr::io {

// A feature cell as a finite number (Python float()); false when it is empty, not a number, nan
// or inf.
inline bool feature_cell(std::string_view text, double& out) noexcept {
  return try_parse_double(text, out) && std::isfinite(out);
}

// As feature_cell, rounded to float32 (as numpy assigns a float into a float32 array); false too
// for a finite double beyond float's range, which the rounding would make inf: a distance head
// never sees an inf, in training or at inference.
inline bool float_feature_cell(std::string_view text, float& out) noexcept {
  double v = 0.0;
  if (!feature_cell(text, v)) return false;
  out = static_cast<float>(v);
  return std::isfinite(out);
}

class Column {
 public:
  Column() = default;
  Column(const CsvReader& csv, std::size_t index) : csv_(&csv), index_(index) {}

  std::string_view text() const { return csv_->field(index_); }
  // rasr::InputError naming file, row and column when the cell is not a number.
  double number() const { return csv_->number(index_); }
  // As number(), and an InputError "...: value must be finite" for nan and inf.
  double finite() const;
  std::string where() const { return csv_->where(index_); }
  const CsvReader& reader() const { return *csv_; }
  std::size_t index() const noexcept { return index_; }

 private:
  const CsvReader* csv_ = nullptr;
  std::size_t index_ = 0;
};

// `name`'s column; rasr::InputError naming the file and the column when the header lacks it.
Column require_column(const CsvReader& csv, std::string_view name);
std::optional<Column> optional_column(const CsvReader& csv, std::string_view name);

// The columns of `names` that the header has, in that order: metadata carried through a reader.
struct PresentColumns {
  std::vector<std::string> names;
  std::vector<Column> columns;
  std::vector<std::string> cells() const;  // the current row's, in names order
};
PresentColumns present_columns(const CsvReader& csv, const std::vector<std::string>& names);

// The readers of one table split over files (a job folder's features.csv,
// heading_predictions.csv, heads/*.csv), advanced row by row together.
class JoinedReaders {
 public:
  // Each reader's `key` column is required up front (readers in order); an empty key: no check
  // (a single file).
  JoinedReaders(std::vector<CsvReader*> readers, std::string_view key);
  // Advances every reader; false at the end of all. rasr::InputError naming the files and the row
  // when one ends before the others or the key cells differ.
  bool next();
  CsvReader& lead() const { return *readers_.front(); }  // the first reader: the progress

 private:
  std::vector<CsvReader*> readers_;
  std::vector<Column> keys_;
};

// What a non-finite feature cell (empty, unparsable, nan, inf) makes of its row.
enum class NonFinite {
  skip,  // the row is dropped (the reference's heading baseline)
  mean,  // the column's mean (FeatureColumnsOptions::means); without means: skip
  fail,  // rasr::InputError naming file, row, column and feature
  zero   // the cell is 0 (the distance heads' inputs, as the reference's safe_float; at inference
         // FeatureTableReader applies the same rule, so heads train on the values they will see)
};

struct FeatureColumnsOptions {
  // The feature columns, in this order; none: every column of the header, in its order, that is
  // not `excluded` and not the target.
  std::optional<std::vector<std::string>> names;
  std::set<std::string> excluded;
  std::string target;  // a required number column; empty: none. A non-finite target skips the row.
  NonFinite non_finite = NonFinite::skip;
  const std::vector<double>* means = nullptr;  // per feature, for NonFinite::mean
  std::vector<std::string> metadata;           // carried through where present, in this order
  // Messages: whose names are missing ("<n> feature columns of <names_owner> are missing") and
  // what a NonFinite::fail message ends with (how to get past it).
  std::string names_owner = "the given names";
  std::string fail_hint;
};

class FeatureColumns {
 public:
  // Finds the columns in `csv`'s header. rasr::InputError naming the file and up to five missing
  // names, or when no feature column is left, or when the target column is missing.
  FeatureColumns(const CsvReader& csv, FeatureColumnsOptions options);

  const std::vector<std::string>& names() const noexcept { return names_; }
  const std::vector<std::string>& metadata_names() const noexcept { return metadata_.names; }
  bool has_target() const noexcept { return target_.has_value(); }

  // Parses the current row's features into values (resized to names().size()) and its target;
  // false when the row is to be skipped (a non-finite target, or a non-finite feature without a
  // mean to stand in).
  bool parse(std::vector<double>& values, double& target) const;
  // The current row's features as float32 into values[0, names().size()), each cell through
  // float_feature_cell (a value beyond float's range is non-finite too), under the same rule; the
  // target is not read (a caller that needs its label reads it as a Column). False when the row
  // is to be skipped.
  bool parse(float* values) const;
  // The current row's metadata cells, in metadata_names() order.
  std::vector<std::string> metadata() const { return metadata_.cells(); }

 private:
  template <typename T>
  bool stand_in(std::size_t feature, T& value) const;

  const CsvReader* csv_;
  FeatureColumnsOptions options_;
  std::vector<std::string> names_;
  std::vector<std::size_t> columns_;
  PresentColumns metadata_;
  std::optional<std::size_t> target_;
};

}  // namespace rasr::io

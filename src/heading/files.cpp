#include "rasr/heading/files.hpp"

#include <cmath>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::heading {
using io::CsvReader;
using io::heading_metadata_columns;
using io::heading_predictions_header;
using io::heading_predictions_line;
using io::try_parse_double;
using io::Progress;
namespace fs = std::filesystem;

namespace {

// The columns of one table a reading needs, and the rule for one row.
class RowParser {
 public:
  RowParser(CsvReader& csv, const HeadingReadOptions& o) : csv_(csv), o_(o) {
    const fs::path& path = csv.path();
    if (o.feature_names) {
      std::vector<std::string> missing;
      for (const auto& name : *o.feature_names) {
        if (auto c = csv.column(name)) columns_.push_back(*c);
        else missing.push_back(name);
      }
      if (!missing.empty()) {
        std::string list;
        for (std::size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
        throw InputError(path.string() + ": " + std::to_string(missing.size()) +
                         " feature columns of the model are missing: " + list + (missing.size() > 5 ? ", ..." : ""));
      }
      names = *o.feature_names;
    } else {
      for (std::size_t c = 0; c < csv.header().size(); ++c) {
        const std::string& name = csv.header()[c];
        if (o.excluded.count(name) || name == o.target_column) continue;
        columns_.push_back(c);
        names.push_back(name);
      }
      if (columns_.empty()) throw InputError(path.string() + ": no feature columns left after the metadata columns");
    }
    if (!o.target_column.empty()) target_ = csv.require_column(o.target_column);
    for (const auto& name : heading_metadata_columns()) {
      if (auto c = csv.column(name)) {
        meta_columns_.push_back(*c);
        metadata_names.push_back(name);
      }
    }
    values.resize(columns_.size());
  }

  // Parses the current row into `values` / `target`; false when the row is to be skipped.
  bool parse() {
    bool finite = true;
    for (std::size_t j = 0; j < columns_.size(); ++j) {
      double v = std::nan("");
      if (!try_parse_double(csv_.field(columns_[j]), v)) v = std::nan("");
      if (!std::isfinite(v)) {
        if (o_.non_finite == NonFinite::fail) {
          throw InputError(csv_.where(columns_[j]) + ": feature '" + names[j] + "' is not a finite number (\"" +
                           std::string(csv_.field(columns_[j])) + "\"); use --non-finite skip or mean");
        }
        if (o_.non_finite == NonFinite::mean && o_.means) v = (*o_.means)[j];
        else finite = false;
      }
      values[j] = v;
    }
    target = 0;
    if (target_ && (!try_parse_double(csv_.field(*target_), target) || !std::isfinite(target))) finite = false;
    return finite;
  }

  std::vector<std::string> metadata() const {
    std::vector<std::string> meta;
    for (std::size_t c : meta_columns_) meta.emplace_back(csv_.field(c));
    return meta;
  }

  std::vector<std::string> names, metadata_names;
  std::vector<double> values;
  double target = 0;

 private:
  CsvReader& csv_;
  const HeadingReadOptions& o_;
  std::vector<std::size_t> columns_, meta_columns_;
  std::optional<std::size_t> target_;
};

}  // namespace

NonFinite parse_non_finite(const std::string& text) {
  if (text == "skip") return NonFinite::skip;
  if (text == "mean") return NonFinite::mean;
  if (text == "fail") return NonFinite::fail;
  throw InvalidArgument("non-finite rule must be skip, mean or fail, got \"" + text + "\"");
}

xt::xtensor<double, 2> HeadingFeatures::matrix() const {
  auto x = xt::xtensor<double, 2>::from_shape({rows.size(), names.size()});
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (std::size_t j = 0; j < names.size(); ++j) x(i, j) = rows[i][j];
  }
  return x;
}

HeadingFeatures read_heading_features(const fs::path& path, const HeadingReadOptions& options) {
  CsvReader csv(path);
  RowParser parser(csv, options);
  HeadingFeatures t;
  t.names = parser.names;
  t.metadata_names = parser.metadata_names;
  Progress progress("rasr-heading: " + path.filename().string(), csv.file_size(), "bytes", options.log);
  while ((options.limit == 0 || t.rows.size() + t.skipped < options.limit) && csv.next()) {
    if (!parser.parse()) {
      ++t.skipped;
      continue;
    }
    t.rows.push_back(parser.values);
    if (!options.target_column.empty()) t.targets.push_back(parser.target);
    t.metadata.push_back(parser.metadata());
    if (options.progress) progress.update(csv.bytes_read());
  }
  if (options.progress) progress.finish();
  return t;
}

RidgePredictReport predict_ridge_headings(const RidgeHeadingModel& model, const fs::path& features,
                                          const fs::path& out, NonFinite non_finite, std::size_t limit, bool progress,
                                          const LogSink& log) {
  // Blocks keep memory bounded on multi-million-row tables; each row's prediction is its own.
  constexpr std::size_t kBlockRows = 8192;
  HeadingReadOptions options;
  options.feature_names = model.feature_names;
  options.non_finite = non_finite;
  options.means = &model.mean;
  CsvReader csv(features);
  RowParser parser(csv, options);
  io::CsvFile file(out);
  file.write(heading_predictions_header(parser.metadata_names));
  Progress bar("rasr-heading: " + features.filename().string(), csv.file_size(), "bytes", log);
  RidgePredictReport report;
  std::vector<std::vector<std::string>> metadata;
  std::vector<double> block;
  std::string text;
  const std::size_t p = parser.names.size();
  auto flush = [&] {
    if (metadata.empty()) return;
    auto x = xt::xtensor<double, 2>::from_shape({metadata.size(), p});
    std::copy(block.begin(), block.end(), x.begin());
    const auto headings = predict_ridge_heading(model, x);
    text.clear();
    for (std::size_t i = 0; i < metadata.size(); ++i) text += heading_predictions_line(metadata[i], headings(i));
    file.write(text);
    report.rows += metadata.size();
    metadata.clear();
    block.clear();
  };
  while ((limit == 0 || report.rows + metadata.size() + report.skipped < limit) && csv.next()) {
    if (!parser.parse()) {
      ++report.skipped;
      continue;
    }
    block.insert(block.end(), parser.values.begin(), parser.values.end());
    metadata.push_back(parser.metadata());
    if (metadata.size() == kBlockRows) flush();
    if (progress) bar.update(csv.bytes_read());
  }
  flush();
  file.commit();
  if (progress) bar.finish();
  return report;
}

}  // namespace rasr::heading

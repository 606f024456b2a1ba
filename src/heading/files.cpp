#include "rasr/heading/files.hpp"

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/named_columns.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::heading {
using io::CsvReader;
using io::heading_metadata_columns;
using io::heading_predictions_header;
using io::heading_predictions_line;
using io::Progress;
namespace fs = std::filesystem;

namespace {

io::FeatureColumnsOptions columns_options(const HeadingReadOptions& o) {
  io::FeatureColumnsOptions c;
  c.names = o.feature_names;
  c.excluded = o.excluded;
  c.target = o.target_column;
  c.non_finite = o.non_finite;
  c.means = o.means;
  c.metadata = heading_metadata_columns();
  c.names_owner = "the model";
  c.fail_hint = "use --non-finite skip or mean";
  return c;
}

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
  const io::FeatureColumns columns(csv, columns_options(options));
  HeadingFeatures t;
  t.names = columns.names();
  t.metadata_names = columns.metadata_names();
  std::vector<double> values;
  double target = 0;
  Progress progress("rasr-heading: " + path.filename().string(), csv.file_size(), "bytes", options.log);
  while ((options.limit == 0 || t.rows.size() + t.skipped < options.limit) && csv.next()) {
    if (!columns.parse(values, target)) {
      ++t.skipped;
      continue;
    }
    t.rows.push_back(values);
    if (columns.has_target()) t.targets.push_back(target);
    t.metadata.push_back(columns.metadata());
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
  const io::FeatureColumns columns(csv, columns_options(options));
  io::CsvFile file(out);
  file.write(heading_predictions_header(columns.metadata_names()));
  Progress bar("rasr-heading: " + features.filename().string(), csv.file_size(), "bytes", log);
  RidgePredictReport report;
  std::vector<std::vector<std::string>> metadata;
  std::vector<double> block;
  std::string text;
  const std::size_t p = columns.names().size();
  std::vector<double> values;
  double target = 0;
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
    if (!columns.parse(values, target)) {
      ++report.skipped;
      continue;
    }
    block.insert(block.end(), values.begin(), values.end());
    metadata.push_back(columns.metadata());
    if (metadata.size() == kBlockRows) flush();
    if (progress) bar.update(csv.bytes_read());
  }
  flush();
  file.commit();
  if (progress) bar.finish();
  return report;
}

}  // namespace rasr::heading

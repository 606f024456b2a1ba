#pragma once
// Feature tables read for the ridge heading baseline, and the baseline run over a table into
// heading_predictions.csv (rasr/io/heading_predictions.hpp): what rasr-heading fit / predict
// and the heads stage of rasr-pairuav run. Compiled in rasr::heading (it predicts through BLAS).
#include <cstddef>
#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "rasr/heading/ridge.hpp"
#include "rasr/log.hpp"
#include "rasr/io/named_columns.hpp"  // NonFinite
#include "rasr/io/pair_table.hpp"  // non_feature_columns

namespace rasr::heading {

// What to do with a row holding a non-finite feature (a non-finite target always drops it): drop
// it (the reference), use the model's training mean (keeps rows aligned with the distance heads),
// or fail. The rule is io's (rasr/io/named_columns.hpp), which reads the tables.
using NonFinite = io::NonFinite;
// "skip", "mean" or "fail"; throws rasr::InvalidArgument otherwise.
NonFinite parse_non_finite(const std::string& text);

// The ridge baseline's features are, as the release's heading_baseline.py takes them, every
// column of the table that is not excluded (by default non_feature_columns(): the pair table's
// metadata, labels and status), not only the descriptor's 422: a table with extra feature
// columns fits and predicts with them too.

// The rows of a feature table, in memory (for fitting).
struct HeadingFeatures {
  std::vector<std::string> names;
  std::vector<std::vector<double>> rows;
  std::vector<double> targets;
  std::vector<std::vector<std::string>> metadata;  // per row, metadata_names present
  std::vector<std::string> metadata_names;
  std::size_t skipped = 0;

  xt::xtensor<double, 2> matrix() const;
};

struct HeadingReadOptions {
  std::optional<std::vector<std::string>> feature_names;  // none: every column not excluded
  std::string target_column;                              // empty: no target
  std::set<std::string> excluded;                         // when feature_names is none
  std::size_t limit = 0;                                  // rows read at most (0: all)
  NonFinite non_finite = NonFinite::skip;
  const std::vector<double>* means = nullptr;             // for NonFinite::mean
  bool progress = true;
  LogSink log;  // progress lines; empty: rasr::io::log_sink(), the process default
};

// Throws rasr::InputError naming the file (and the missing columns, or the row and column).
HeadingFeatures read_heading_features(const std::filesystem::path& path, const HeadingReadOptions& options);

struct RidgePredictReport {
  std::size_t rows = 0, skipped = 0;
};

// The ridge baseline over a feature table, streamed in blocks of rows, into
// heading_predictions.csv (written atomically).
RidgePredictReport predict_ridge_headings(const RidgeHeadingModel& model, const std::filesystem::path& features,
                                          const std::filesystem::path& out, NonFinite non_finite = NonFinite::skip,
                                          std::size_t limit = 0, bool progress = true, const LogSink& log = {});

}  // namespace rasr::heading

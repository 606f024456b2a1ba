#pragma once
// The heading estimators run over files, as rasr-heading runs them (compiled in rasr::heading):
// the ridge baseline fitted on a labelled feature table, and the geometric heading of
// rasr-backbone point-map dumps written as heading_predictions.csv. The row-level pieces
// (feature-table reading, ridge prediction over a table, the CSV's format) are in
// rasr/heading/files.hpp and rasr/io/heading_predictions.hpp.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/heading_estimators.hpp"
#include "rasr/log.hpp"

namespace rasr::heading {

struct RidgeTableOptions {
  std::string target_column = "heading_num";               // heading label, degrees
  std::optional<std::vector<std::string>> metadata_columns;  // not features; none: io::non_feature_columns()
  double alpha = 1e-2;                                       // ridge penalty (not on the bias)
  std::size_t limit = 0;                                     // rows read at most (0: all)
  bool progress = true;
  LogSink log;  // progress lines; empty: rasr::io::log_sink(), the process default
};

struct RidgeTableFit {
  RidgeHeadingModel model;
  std::size_t rows = 0;     // rows fitted
  std::size_t skipped = 0;  // rows with a non-finite feature or label
};

// Reads the table and fits the ridge sin/cos baseline on its rows (features: every column that is
// not a metadata column or the target). Throws rasr::InputError naming the file when no row is
// usable.
RidgeTableFit fit_ridge_heading_table(const std::filesystem::path& features, const RidgeTableOptions& options = {});

// Where a pair's point maps come from, with the metadata columns heading_predictions.csv carries.
struct PointMapSources {
  std::vector<std::filesystem::path> sources;  // dump folders or file prefixes
  std::vector<std::string> metadata_names;
  std::vector<std::vector<std::string>> metadata;  // per source
};

// Sources given one by one: the metadata is the source itself, in a column "pointmaps".
PointMapSources point_map_sources(const std::vector<std::string>& sources);
// A manifest CSV: its `column` names each source (relative to the CSV's folder unless absolute);
// its metadata columns (io::heading_metadata_columns(), those present) are carried over.
PointMapSources point_map_manifest(const std::filesystem::path& manifest, const std::string& column = "pointmaps");

// The geometric heading of one dump (rasr/io/point_map_dump.hpp); errors name the source.
GeometricHeading geometric_heading_of_dump(const std::filesystem::path& source, const GeometricOptions& options);

struct GeometricTableOptions {
  GeometricOptions geometric;
  bool diagnostics = false;  // also yaw_ab_deg, yaw_ba_deg, scale_ab, scale_ba, inliers_ab, inliers_ba
  bool progress = true;
  LogSink log;  // progress lines; empty: rasr::io::log_sink(), the process default
};

// The geometric heading of every source, written as heading_predictions.csv (atomically);
// returns the number of rows written.
std::size_t write_geometric_headings(const PointMapSources& sources, const std::filesystem::path& out,
                                     const GeometricTableOptions& options = {});

}  // namespace rasr::heading

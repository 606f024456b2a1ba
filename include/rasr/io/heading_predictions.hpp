#pragma once
// heading_predictions.csv, the heading estimates (phi, degrees) that rasr-calibrate reads: the
// metadata columns of the input (manifest_index, scene_id, pair_id, json_rel_path, image_a,
// image_b, those present), heading_pred with 6 decimals, optional extra columns (distance_geo
// first in the geometric heading's tables); CRLF line ends
// and quoting as Python's csv module writes them (the reference files).
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/io/pair_table.hpp"

namespace rasr::io {

// The metadata columns carried into heading_predictions.csv when present, in this order: the
// pair table's metadata (pair_metadata_columns()).
inline const std::vector<std::string>& heading_metadata_columns() { return pair_metadata_columns(); }

// heading_pred as written: %.6f ("nan" for a pair without an estimate).
std::string heading_value(double phi);

// The header line and one row, line ends included.
std::string heading_predictions_header(const std::vector<std::string>& metadata_names,
                                       const std::vector<std::string>& extra_names = {});
std::string heading_predictions_line(const std::vector<std::string>& metadata, double phi,
                                     const std::vector<std::string>& extra = {});

// The geometric heading's table (pair_table.hpp): heading_pred, then distance_geo (metres, as
// heading_value writes it), then `extra`.
std::string geometric_headings_header(const std::vector<std::string>& metadata_names,
                                      const std::vector<std::string>& extra_names = {});
std::string geometric_headings_line(const std::vector<std::string>& metadata, double phi, double distance_geo,
                                    const std::vector<std::string>& extra = {});

// A copy of the heading table `heading` in which a heading_pred that is not finite becomes 0
// (what a submission must hold for a pair without an estimate); CRLF, cells as read.
void write_packaged_heading_predictions(const std::filesystem::path& heading, const std::filesystem::path& out);

}  // namespace rasr::io

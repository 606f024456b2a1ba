#pragma once
// Reading labelled calibration tables and writing the synthetic benchmark's files
// (compiled in rasr::fit, src/fit/table_io.cpp).
//
// Calibration CSV columns (any order, extra columns ignored):
//   scene_id, range_num, heading_num, distance_head_a, distance_head_b, distance_head_c,
//   distance_head_d, heading_pred
// and optionally distance_geo (the pose fit's geometric distance: Table 1's rows), is_valid (rows
// not valid are left out and counted in invalid_excluded) and image_a, image_b (self-pairs).
// Or a split job's folder (rasr-pairuav --out of a labelled split, or rasr-extract --heading-out
// and rasr-heads writing the same names), joined row by row on manifest_index:
//   features.csv             scene_id, range_num, heading_num, is_valid, image_a, image_b
//   heading_predictions.csv  heading_pred, distance_geo (the geometric heading's table)
//   heads/<head>.csv         range_pred, one file per head column (distance_head_a.csv ...)
// Feature CSV (head training): pair_id, scene_id, range_num, heading_num, is_valid, then the
// feature columns.
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/fit/synthetic.hpp"
#include "rasr/fit/table.hpp"
#include "rasr/log.hpp"

namespace rasr::fit {

// Throws rasr::InputError naming the file, and the row and column of a bad value (in a job folder
// also files whose rows disagree). Each function here sends its progress lines to `log` (empty:
// rasr::io::log_sink(), the process default).
LabelledTable read_labelled_table(const std::filesystem::path& path,
                                  const std::vector<std::string>& head_columns = default_head_names(),
                                  const LogSink& log = {});

// Writes the generator's rows as a calibration CSV (atomically, with progress).
void write_synthetic_csv(const std::filesystem::path& path, const SyntheticGenerator& generator,
                         const LogSink& log = {});
// Writes the generator's feature rows (needs config().feature_count > 0).
void write_feature_csv(const std::filesystem::path& path, const SyntheticGenerator& generator,
                       const LogSink& log = {});
// Writes a table (e.g. a split part) as a calibration CSV.
void write_labelled_table(const std::filesystem::path& path, const LabelledTable& table, const LogSink& log = {});

}  // namespace rasr::fit

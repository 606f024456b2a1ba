#pragma once
// The pair manifest: the pair table of a split as CSV, one row per pair in the order the job
// takes them, with the pair table's metadata and label columns (rasr/io/pair_table.hpp)
//   manifest_index, scene_id, pair_id, json_rel_path, image_a, image_b, heading_num, range_num
// (any column order; other columns are ignored). rasr-extract --manifest reads the pair order and
// the image references from it instead of walking the JSON tree, as the reference's production
// extractor does. heading_num and range_num may be empty (NaN: the test split has no labels).
#include <array>
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/io/pair_table.hpp"

namespace rasr::io {

// A manifest row is a pair-table row (the status and feature fields stay at their defaults).
using PairRecord = PairRow;

const std::array<std::string, 8>& manifest_columns();

// Reads a manifest. Throws rasr::InputError naming the file, row and column for a missing
// column, an unparsable or duplicate manifest_index, an empty image reference or a non-numeric
// label.
std::vector<PairRecord> read_manifest(const std::filesystem::path& path);

// Writes `records` as a manifest (atomically; CRLF line ends and Python csv quoting, numbers as
// Python's repr), readable by read_manifest.
void write_manifest(const std::filesystem::path& path, const std::vector<PairRecord>& records);

// The manifest of a split folder: list_pairs() in the reference order, each JSON read with
// read_pair_json(). Throws rasr::InputError naming the JSON that cannot be read.
std::vector<PairRecord> manifest_from_split(const std::filesystem::path& split_root);

}  // namespace rasr::io

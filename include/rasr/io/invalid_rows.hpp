#pragma once
// invalid_rows.csv: the pairs a split job could not give a command to (manifest_index,
// json_rel_path, failure_reason; CRLF), and the two ways they are found: a feature table's rows
// whose is_valid is not true, a heading table's rows without a finite heading_pred.
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace rasr::io {

struct InvalidRow {
  std::size_t manifest_index = 0;
  std::string json_rel_path, failure_reason;
};

// Every row of the feature table `features` whose is_valid is not true; `rows` gets the number
// of data rows. Throws rasr::InputError naming the file, row and column.
std::vector<InvalidRow> invalid_rows_of(const std::filesystem::path& features, std::size_t& rows);

// Rows of a heading CSV without a finite heading_pred (a failed pair, or a geometric fit that
// found no rotation); the failure reason quotes the cell.
std::vector<InvalidRow> rows_without_heading(const std::filesystem::path& heading);

void write_invalid_rows(const std::filesystem::path& path, const std::vector<InvalidRow>& rows);

}  // namespace rasr::io

#include "rasr/io/invalid_rows.hpp"

#include <cmath>

#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/output_file.hpp"
#include "rasr/io/pair_table.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

// Every row whose is_valid is not true, and the number of rows.
std::vector<InvalidRow> invalid_rows_of(const fs::path& features, std::size_t& rows) {
  CsvReader csv(features);
  const std::size_t index = csv.require_column("manifest_index"), valid = csv.require_column("is_valid");
  const auto rel = csv.column("json_rel_path"), reason = csv.column("failure_reason");
  std::vector<InvalidRow> out;
  rows = 0;
  while (csv.next()) {
    ++rows;
    if (is_valid_flag(csv.field(valid))) continue;
    InvalidRow r;
    r.manifest_index = static_cast<std::size_t>(parse_int(csv.field(index), csv.where(index)));
    if (rel) r.json_rel_path = std::string(csv.field(*rel));
    if (reason) r.failure_reason = std::string(csv.field(*reason));
    out.push_back(std::move(r));
  }
  return out;
}

// Rows of a heading CSV without a finite heading_pred (a failed pair, or a geometric fit that
// found no rotation), as InvalidRows.
std::vector<InvalidRow> rows_without_heading(const fs::path& heading) {
  CsvReader csv(heading);
  const std::size_t index = csv.require_column("manifest_index"), value = csv.require_column("heading_pred");
  const auto rel = csv.column("json_rel_path");
  std::vector<InvalidRow> out;
  while (csv.next()) {
    double phi = 0;
    if (try_parse_double(csv.field(value), phi) && std::isfinite(phi)) continue;
    InvalidRow r;
    r.manifest_index = static_cast<std::size_t>(parse_int(csv.field(index), csv.where(index)));
    if (rel) r.json_rel_path = std::string(csv.field(*rel));
    r.failure_reason = "heading:no finite heading estimate (\"" + std::string(csv.field(value)) + "\")";
    out.push_back(std::move(r));
  }
  return out;
}

void write_invalid_rows(const fs::path& path, const std::vector<InvalidRow>& rows) {
  std::string text = csv_header({"manifest_index", "json_rel_path", "failure_reason"}, LineEnd::crlf);
  for (const auto& r : rows) {
    CsvLine<std::string>(text, LineEnd::crlf)
        .integer(static_cast<long long>(r.manifest_index))
        .text(r.json_rel_path)
        .text(r.failure_reason)
        .end();
  }
  write_file(path, text);
}

}  // namespace rasr::io

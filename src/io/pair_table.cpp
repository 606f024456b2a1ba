#include "rasr/io/pair_table.hpp"

#include <algorithm>
#include <cctype>
#include <unordered_set>

#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"

namespace rasr::io {
namespace {

std::vector<std::string> joined(std::initializer_list<const std::vector<std::string>*> parts) {
  std::vector<std::string> out;
  for (const auto* p : parts) out.insert(out.end(), p->begin(), p->end());
  return out;
}

}  // namespace

const std::vector<std::string>& pair_metadata_columns() {
  static const std::vector<std::string> c = {"manifest_index", "scene_id", "pair_id",
                                             "json_rel_path",  "image_a",  "image_b"};
  return c;
}

const std::vector<std::string>& pair_label_columns() {
  static const std::vector<std::string> c = {"heading_num", "range_num"};
  return c;
}

const std::vector<std::string>& pair_status_columns() {
  static const std::vector<std::string> c = {"is_valid", "failure_reason", "pair_wall_seconds"};
  return c;
}

const std::vector<std::string>& pair_leading_columns() {
  static const std::vector<std::string> c =
      joined({&pair_metadata_columns(), &pair_label_columns(), &pair_status_columns()});
  return c;
}

const std::vector<std::string>& non_feature_columns() {
  static const std::vector<std::string> aliases = {"range_true", "heading_true"};
  static const std::vector<std::string> c = joined({&pair_metadata_columns(), &pair_label_columns(), &aliases,
                                                    &pair_status_columns()});
  return c;
}

const std::string& heading_column() {
  static const std::string c = "heading_pred";
  return c;
}

const std::string& distance_geo_column() {
  static const std::string c = "distance_geo";
  return c;
}

bool is_valid_flag(std::string_view text) noexcept {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
  if (text.size() > 4) return false;
  char lower[4];
  for (std::size_t i = 0; i < text.size(); ++i) {
    lower[i] = static_cast<char>(std::tolower(static_cast<unsigned char>(text[i])));
  }
  const std::string_view t(lower, text.size());
  return t == "1" || t == "true" || t == "yes";
}

std::string feature_table_header(const std::vector<std::string>& feature_names) {
  std::string line;
  CsvLine<std::string>(line, LineEnd::crlf).texts(pair_leading_columns()).texts(feature_names).end();
  return line;
}

std::string feature_table_line(const PairRow& row, std::size_t feature_count) {
  std::string text;
  text.reserve(64 + 22 * feature_count);
  CsvLine<std::string> line(text, LineEnd::crlf);
  line.integer(static_cast<long long>(row.manifest_index));
  for (const std::string* s : {&row.scene_id, &row.pair_id, &row.json_rel_path, &row.image_a, &row.image_b}) line.text(*s);
  line.python(row.heading_num).python(row.range_num).raw(row.is_valid ? "True" : "False");
  line.text(row.failure_reason).python(row.pair_wall_seconds);
  for (std::size_t i = 0; i < feature_count; ++i) i < row.features.size() ? line.python(row.features[i]) : line.empty();
  line.end();
  return text;
}

std::vector<std::string> training_feature_columns(const std::vector<std::string>& header, const std::string& where) {
  const auto& descriptor = descriptor::feature_names();
  const std::unordered_set<std::string> present(header.begin(), header.end());
  const bool any_descriptor = std::any_of(descriptor.begin(), descriptor.end(),
                                          [&](const std::string& n) { return present.count(n) > 0; });
  if (any_descriptor) {
    std::vector<std::string> missing;
    for (const auto& n : descriptor) {
      if (!present.count(n)) missing.push_back(n);
    }
    if (!missing.empty()) {
      std::string list;
      for (std::size_t i = 0; i < missing.size() && i < 5; ++i) list += (i ? ", " : "") + missing[i];
      throw InputError(where + ": a descriptor table without " + std::to_string(missing.size()) + " of the " +
                       std::to_string(descriptor.size()) + " descriptor columns: " + list +
                       (missing.size() > 5 ? ", ..." : ""));
    }
    return {descriptor.begin(), descriptor.end()};
  }
  const auto& excluded = non_feature_columns();
  std::vector<std::string> out;
  for (const auto& c : header) {
    if (std::find(excluded.begin(), excluded.end(), c) == excluded.end()) out.push_back(c);
  }
  if (out.empty()) throw InputError(where + ": no feature columns (only pair-table metadata, label and status columns)");
  return out;
}

}  // namespace rasr::io

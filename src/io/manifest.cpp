#include "rasr/io/manifest.hpp"

#include <cmath>
#include <unordered_map>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/pair_table.hpp"

namespace rasr::io {

const std::array<std::string, 8>& manifest_columns() {
  // The pair table's metadata, then its labels.
  static const std::array<std::string, 8> columns = [] {
    std::array<std::string, 8> c;
    std::size_t k = 0;
    for (const auto* part : {&pair_metadata_columns(), &pair_label_columns()})
      for (const auto& name : *part) c.at(k++) = name;
    return c;
  }();
  return columns;
}

std::vector<PairRecord> read_manifest(const std::filesystem::path& path) {
  CsvReader csv(path);
  std::array<std::size_t, 8> col{};
  for (std::size_t k = 0; k < col.size(); ++k) col[k] = csv.require_column(manifest_columns()[k]);
  std::vector<PairRecord> records;
  std::unordered_map<std::size_t, std::size_t> row_of;  // manifest_index -> data row, for duplicates
  while (csv.next()) {
    PairRecord r;
    const long long index = parse_int(csv.field(col[0]), csv.where(col[0]));
    if (index < 0) throw InputError(csv.where(col[0]) + ": manifest_index " + std::to_string(index) + " is negative");
    r.manifest_index = static_cast<std::size_t>(index);
    const auto [it, fresh] = row_of.emplace(r.manifest_index, csv.row_number());
    if (!fresh)
      throw InputError(csv.where(col[0]) + ": manifest_index " + std::to_string(index) + " repeats row " +
                       std::to_string(it->second));
    r.scene_id = csv.field(col[1]);
    r.pair_id = csv.field(col[2]);
    r.json_rel_path = csv.field(col[3]);
    r.image_a = csv.field(col[4]);
    r.image_b = csv.field(col[5]);
    for (std::size_t k : {4, 5})
      if (csv.field(col[k]).empty()) throw InputError(csv.where(col[k]) + ": empty image reference");
    for (std::size_t k : {6, 7}) {
      const std::string_view text = csv.field(col[k]);
      double& value = k == 6 ? r.heading_num : r.range_num;
      if (text.find_first_not_of(" \t") != std::string_view::npos) value = parse_double(text, csv.where(col[k]));
    }
    records.push_back(std::move(r));
  }
  return records;
}

void write_manifest(const std::filesystem::path& path, const std::vector<PairRecord>& records) {
  CsvFile file(path);
  std::string lines = csv_header({manifest_columns().begin(), manifest_columns().end()}, LineEnd::crlf);
  for (const PairRecord& r : records) {
    CsvLine<std::string> line(lines, LineEnd::crlf);
    line.integer(static_cast<long long>(r.manifest_index));
    for (const std::string* s : {&r.scene_id, &r.pair_id, &r.json_rel_path, &r.image_a, &r.image_b}) line.text(*s);
    // An unlabelled pair (the test split) is left empty.
    for (double v : {r.heading_num, r.range_num}) std::isnan(v) ? line.empty() : line.python(v);
    line.end();
    file.write_if_large(lines);
  }
  file.write_all(lines);
  file.commit();
}

std::vector<PairRecord> manifest_from_split(const std::filesystem::path& split_root) {
  std::vector<PairRecord> records;
  for (const PairFile& pair : list_pairs(split_root)) {
    const PairLabels labels = read_pair_json(pair.json_path);
    PairRecord r;
    r.manifest_index = pair.manifest_index;
    r.scene_id = pair.scene_id;
    r.pair_id = pair.pair_id;
    r.json_rel_path = pair.json_rel_path;
    r.image_a = labels.image_a;
    r.image_b = labels.image_b;
    r.heading_num = labels.heading_num;
    r.range_num = labels.range_num;
    records.push_back(std::move(r));
  }
  return records;
}

}  // namespace rasr::io

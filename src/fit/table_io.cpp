#include "rasr/fit/table_io.hpp"

#include <fmt/format.h>

#include <cmath>
#include <functional>
#include <unordered_map>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/calibration.hpp"  // is_self_pair
#include "rasr/io/csv.hpp"
#include "rasr/io/pair_table.hpp"  // is_valid_flag
#include "rasr/io/format.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::fit {

LabelledTable read_labelled_table(const std::filesystem::path& path, const std::vector<std::string>& head_columns,
                                  const LogSink& log) {
  io::CsvReader csv(path);
  const std::size_t scene_col = csv.require_column("scene_id");
  const std::size_t range_col = csv.require_column("range_num");
  const std::size_t heading_col = csv.require_column("heading_num");
  const std::size_t phi_col = csv.require_column("heading_pred");
  std::vector<std::size_t> head_cols;
  for (const auto& name : head_columns) head_cols.push_back(csv.require_column(name));
  // Optional: the geometric distance, the validity flag, the image ids (self-pairs).
  const auto geo_col = csv.column("distance_geo"), valid_col = csv.column("is_valid");
  const auto image_a = csv.column("image_a"), image_b = csv.column("image_b");
  LabelledTable table;
  table.heads = head_cols.size();
  table.head_names = head_columns;
  std::unordered_map<std::string, std::uint32_t> scenes;
  io::Progress progress("reading " + path.filename().string(), csv.file_size(), "bytes", log);
  auto finite = [&](std::size_t col) {
    const double v = csv.number(col);
    if (!std::isfinite(v)) throw InputError(csv.where(col) + ": value must be finite");
    return v;
  };
  while (csv.next()) {
    // Invalid rows (failed pairs) are neither fitted nor scored; they are counted.
    if (valid_col && !io::is_valid_flag(csv.field(*valid_col))) {
      ++table.invalid_excluded;
      continue;
    }
    const std::string scene(csv.field(scene_col));
    auto [it, inserted] = scenes.emplace(scene, static_cast<std::uint32_t>(table.scene_names.size()));
    if (inserted) table.scene_names.push_back(scene);
    table.scene.push_back(it->second);
    table.range.push_back(finite(range_col));
    table.heading.push_back(finite(heading_col));
    table.heading_pred.push_back(finite(phi_col));
    for (std::size_t c : head_cols) table.candidates.push_back(finite(c));
    if (geo_col) table.distance_geo.push_back(finite(*geo_col));
    if (image_a && image_b) table.self_pair.push_back(is_self_pair(csv.field(*image_a), csv.field(*image_b)) ? 1 : 0);
    if ((table.rows() & 0xffff) == 0) progress.update(csv.bytes_read());
  }
  progress.update(csv.file_size());
  progress.finish();
  if (table.rows() == 0) throw InputError(path.string() + ": no data rows");
  return table;
}

namespace {

// Writes `header` then `rows` lines made by `row`, atomically, with progress.
void write_rows(const std::filesystem::path& path, std::size_t rows, const std::string& header,
                const std::function<void(std::size_t, fmt::memory_buffer&)>& row, const LogSink& log) {
  formats::AtomicFile file(path);
  fmt::memory_buffer buf;
  buf.append(header.data(), header.data() + header.size());
  io::Progress progress("writing " + path.filename().string(), rows, "rows", log);
  for (std::size_t i = 0; i < rows; ++i) {
    row(i, buf);
    if (buf.size() > (1u << 20)) {
      file.write(buf.data(), buf.size());
      buf.clear();
      progress.update(i + 1);
    }
  }
  file.write(buf.data(), buf.size());
  progress.update(rows);
  progress.finish();
  file.commit();
}

std::string calibration_header(const std::vector<std::string>& heads, bool geo) {
  std::string header = "pair_id,scene_id,range_num,heading_num";
  for (const auto& h : heads) header += "," + h;
  return header + ",heading_pred" + (geo ? ",distance_geo\n" : "\n");
}

}  // namespace

void write_synthetic_csv(const std::filesystem::path& path, const SyntheticGenerator& generator, const LogSink& log) {
  write_rows(path, generator.config().rows, calibration_header(default_head_names(), true), [&](std::size_t i, fmt::memory_buffer& buf) {
    const SyntheticRow r = generator.row(i);
    fmt::format_to(std::back_inserter(buf), "{},{},{},{}", i, SyntheticGenerator::scene_name(r.scene), r.range, r.heading);
    for (double c : r.candidates) {
      buf.push_back(',');
      io::append_fixed(buf, c, 6);
    }
    buf.push_back(',');
    io::append_fixed(buf, r.heading_pred, 6);
    buf.push_back(',');
    io::append_fixed(buf, r.distance_geo, 6);
    buf.push_back('\n');
  }, log);
}

void write_labelled_table(const std::filesystem::path& path, const LabelledTable& table, const LogSink& log) {
  table.validate();
  write_rows(path, table.rows(), calibration_header(table.head_names, table.has_geo()), [&](std::size_t i, fmt::memory_buffer& buf) {
    fmt::format_to(std::back_inserter(buf), "{},{},{},{}", i, io::csv_field(table.scene_names[table.scene[i]]),
                   table.range[i], table.heading[i]);
    for (std::size_t m = 0; m < table.heads; ++m) {
      buf.push_back(',');
      io::append_fixed(buf, table.candidate(i, m), 6);
    }
    buf.push_back(',');
    io::append_fixed(buf, table.heading_pred[i], 6);
    if (table.has_geo()) {
      buf.push_back(',');
      io::append_fixed(buf, table.distance_geo[i], 6);
    }
    buf.push_back('\n');
  }, log);
}

void write_feature_csv(const std::filesystem::path& path, const SyntheticGenerator& generator, const LogSink& log) {
  const std::size_t features = generator.config().feature_count;
  if (features == 0) throw InvalidArgument("write_feature_csv: the generator has feature_count = 0");
  std::string header = "pair_id,scene_id,range_num,heading_num,is_valid";
  for (std::size_t j = 0; j < features; ++j) header += "," + SyntheticGenerator::feature_name(j);
  header += "\n";
  std::vector<float> values(features);
  write_rows(path, generator.config().rows, header, [&](std::size_t i, fmt::memory_buffer& buf) {
    const SyntheticRow r = generator.row(i);
    const bool valid = generator.feature_row_valid(i);
    fmt::format_to(std::back_inserter(buf), "{},{},{},{},{}", i, SyntheticGenerator::scene_name(r.scene), r.range,
                   r.heading, valid ? "True" : "False");
    generator.features(i, r, values.data());
    for (float v : values) fmt::format_to(std::back_inserter(buf), ",{:.6g}", v);
    buf.push_back('\n');
  }, log);
}

}  // namespace rasr::fit

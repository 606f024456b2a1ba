#include "rasr/fit/table_io.hpp"

#include <fmt/format.h>

#include <functional>
#include <memory>
#include <optional>
#include <unordered_map>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/calibration.hpp"  // is_self_pair
#include "rasr/io/csv.hpp"
#include "rasr/io/pair_table.hpp"  // is_valid_flag
#include "rasr/io/format.hpp"
#include "rasr/io/named_columns.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::fit {

namespace {

namespace fs = std::filesystem;

// Where each field of a labelled row comes from: one calibration CSV, or the files of a split
// job joined row by row on manifest_index.
struct RowSources {
  io::JoinedReaders* rows = nullptr;
  io::Column scene, range, heading, phi;
  std::vector<io::Column> heads;
  std::optional<io::Column> geo, valid, image_a, image_b;
};

LabelledTable read_rows(const RowSources& s, const std::vector<std::string>& head_columns, const fs::path& path,
                        const LogSink& log) {
  LabelledTable table;
  table.heads = s.heads.size();
  table.head_names = head_columns;
  std::unordered_map<std::string, std::uint32_t> scenes;
  const io::CsvReader& lead = s.rows->lead();
  io::Progress progress("reading " + path.filename().string(), lead.file_size(), "bytes", log);
  while (s.rows->next()) {
    // Invalid rows (failed pairs) are neither fitted nor scored; they are counted.
    if (s.valid && !io::is_valid_flag(s.valid->text())) {
      ++table.invalid_excluded;
      continue;
    }
    const std::string scene(s.scene.text());
    auto [it, inserted] = scenes.emplace(scene, static_cast<std::uint32_t>(table.scene_names.size()));
    if (inserted) table.scene_names.push_back(scene);
    table.scene.push_back(it->second);
    table.range.push_back(s.range.finite());
    table.heading.push_back(s.heading.finite());
    table.heading_pred.push_back(s.phi.finite());
    for (const io::Column& c : s.heads) table.candidates.push_back(c.finite());
    if (s.geo) table.distance_geo.push_back(s.geo->finite());
    if (s.image_a && s.image_b) table.self_pair.push_back(is_self_pair(s.image_a->text(), s.image_b->text()) ? 1 : 0);
    if ((table.rows() & 0xffff) == 0) progress.update(lead.bytes_read());
  }
  progress.update(lead.file_size());
  progress.finish();
  if (table.rows() == 0) throw InputError(path.string() + ": no data rows");
  return table;
}

// rasr-pairuav's (or rasr-extract + rasr-heads') output folder: features.csv (labels, scenes,
// validity, image ids), heading_predictions.csv (heading_pred, distance_geo) and
// heads/<head column>.csv (range_pred).
LabelledTable read_job_folder(const fs::path& dir, const std::vector<std::string>& head_columns, const LogSink& log) {
  io::CsvReader features(dir / "features.csv");
  io::CsvReader heading(dir / "heading_predictions.csv");
  std::vector<std::unique_ptr<io::CsvReader>> heads;
  for (const auto& name : head_columns) heads.push_back(std::make_unique<io::CsvReader>(dir / "heads" / (name + ".csv")));
  std::vector<io::CsvReader*> readers{&features, &heading};
  for (auto& h : heads) readers.push_back(h.get());
  io::JoinedReaders rows(std::move(readers), "manifest_index");
  RowSources s;
  s.rows = &rows;
  s.scene = io::require_column(features, "scene_id");
  s.range = io::require_column(features, "range_num");
  s.heading = io::require_column(features, "heading_num");
  s.phi = io::require_column(heading, io::heading_column());
  for (auto& h : heads) s.heads.push_back(io::require_column(*h, "range_pred"));
  s.geo = io::optional_column(heading, io::distance_geo_column());
  s.valid = io::optional_column(features, "is_valid");
  s.image_a = io::optional_column(features, "image_a");
  s.image_b = io::optional_column(features, "image_b");
  return read_rows(s, head_columns, dir, log);
}

}  // namespace

LabelledTable read_labelled_table(const std::filesystem::path& path, const std::vector<std::string>& head_columns,
                                  const LogSink& log) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return read_job_folder(path, head_columns, log);
  io::CsvReader csv(path);
  io::JoinedReaders rows({&csv}, {});
  RowSources s;
  s.rows = &rows;
  s.scene = io::require_column(csv, "scene_id");
  s.range = io::require_column(csv, "range_num");
  s.heading = io::require_column(csv, "heading_num");
  s.phi = io::require_column(csv, io::heading_column());
  for (const auto& name : head_columns) s.heads.push_back(io::require_column(csv, name));
  // Optional: the geometric distance, the validity flag, the image ids (self-pairs).
  s.geo = io::optional_column(csv, io::distance_geo_column());
  s.valid = io::optional_column(csv, "is_valid");
  s.image_a = io::optional_column(csv, "image_a");
  s.image_b = io::optional_column(csv, "image_b");
  return read_rows(s, head_columns, path, log);
}

namespace {

using Line = io::CsvLine<fmt::memory_buffer>;

// Writes `header` then `rows` lines whose cells `row` adds, atomically, with progress.
void write_rows(const std::filesystem::path& path, std::size_t rows, const std::string& header,
                const std::function<void(std::size_t, Line&)>& row, const LogSink& log) {
  io::CsvFile file(path);
  fmt::memory_buffer buf;
  buf.append(header.data(), header.data() + header.size());
  io::Progress progress("writing " + path.filename().string(), rows, "rows", log);
  for (std::size_t i = 0; i < rows; ++i) {
    Line line(buf, io::LineEnd::lf);
    row(i, line);
    line.end();
    if (buf.size() > (1u << 20)) {
      file.write_all(buf);
      progress.update(i + 1);
    }
  }
  file.write_all(buf);
  progress.update(rows);
  progress.finish();
  file.commit();
}

std::string calibration_header(const std::vector<std::string>& heads, bool geo) {
  std::vector<std::string> columns{"pair_id", "scene_id", "range_num", "heading_num"};
  columns.insert(columns.end(), heads.begin(), heads.end());
  columns.push_back(io::heading_column());
  if (geo) columns.push_back(io::distance_geo_column());
  return io::csv_header(columns, io::LineEnd::lf);
}

}  // namespace

void write_synthetic_csv(const std::filesystem::path& path, const SyntheticGenerator& generator, const LogSink& log) {
  write_rows(path, generator.config().rows, calibration_header(default_head_names(), true), [&](std::size_t i, Line& line) {
    const SyntheticRow r = generator.row(i);
    line.integer(static_cast<long long>(i)).raw(SyntheticGenerator::scene_name(r.scene)).shortest(r.range).shortest(r.heading);
    for (double c : r.candidates) line.fixed(c, 6);
    line.fixed(r.heading_pred, 6).fixed(r.distance_geo, 6);
  }, log);
}

void write_labelled_table(const std::filesystem::path& path, const LabelledTable& table, const LogSink& log) {
  table.validate();
  write_rows(path, table.rows(), calibration_header(table.head_names, table.has_geo()), [&](std::size_t i, Line& line) {
    line.integer(static_cast<long long>(i)).text(table.scene_names[table.scene[i]]);
    line.shortest(table.range[i]).shortest(table.heading[i]);
    for (std::size_t m = 0; m < table.heads; ++m) line.fixed(table.candidate(i, m), 6);
    line.fixed(table.heading_pred[i], 6);
    if (table.has_geo()) line.fixed(table.distance_geo[i], 6);
  }, log);
}

void write_feature_csv(const std::filesystem::path& path, const SyntheticGenerator& generator, const LogSink& log) {
  const std::size_t features = generator.config().feature_count;
  if (features == 0) throw InvalidArgument("write_feature_csv: the generator has feature_count = 0");
  std::vector<std::string> columns{"pair_id", "scene_id", "range_num", "heading_num", "is_valid"};
  for (std::size_t j = 0; j < features; ++j) columns.push_back(SyntheticGenerator::feature_name(j));
  std::vector<float> values(features);
  write_rows(path, generator.config().rows, io::csv_header(columns, io::LineEnd::lf), [&](std::size_t i, Line& line) {
    const SyntheticRow r = generator.row(i);
    const bool valid = generator.feature_row_valid(i);
    line.integer(static_cast<long long>(i)).raw(SyntheticGenerator::scene_name(r.scene)).shortest(r.range);
    line.shortest(r.heading).raw(valid ? "True" : "False");
    generator.features(i, r, values.data());
    for (float v : values) line.general(v, 6);
  }, log);
}

}  // namespace rasr::fit

#include "rasr/fit/table_io.hpp"

#include <fmt/format.h>

#include <cmath>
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
#include "rasr/io/progress.hpp"

namespace rasr::fit {

namespace {

namespace fs = std::filesystem;

// One cell of a row: a column of one of the readers advanced together.
struct Cell {
  io::CsvReader* csv = nullptr;
  std::size_t column = 0;
};

// Where each field of a labelled row comes from: one calibration CSV, or the files of a split
// job joined row by row (their manifest_index cells must agree).
struct RowSources {
  std::vector<io::CsvReader*> readers;  // advanced together; the first one drives the progress
  std::vector<Cell> manifest_index;     // one per reader when joining
  Cell scene, range, heading, phi;
  std::vector<Cell> heads;
  std::optional<Cell> geo, valid, image_a, image_b;
};

std::optional<Cell> optional_cell(io::CsvReader& csv, const std::string& name) {
  if (auto c = csv.column(name)) return Cell{&csv, *c};
  return std::nullopt;
}

// Advances every reader; false at the end of all. Readers that end early or rows whose
// manifest_index differ are errors naming the files and the row.
bool next_row(RowSources& s) {
  io::CsvReader *ended = nullptr, *going = nullptr;
  for (io::CsvReader* r : s.readers) (r->next() ? going : ended) = r;
  if (!going) return false;
  if (ended)
    throw InputError(fmt::format("{} ends before {}: the files of a job folder must list the same pairs",
                                 ended->path().string(), going->where()));
  for (const Cell& c : s.manifest_index) {
    const Cell& first = s.manifest_index.front();
    if (c.csv->field(c.column) != first.csv->field(first.column))
      throw InputError(fmt::format("{}: manifest_index {} where {} has {}: the files of a job folder must list the "
                                   "same pairs in the same order",
                                   c.csv->where(c.column), c.csv->field(c.column), first.csv->path().string(),
                                   first.csv->field(first.column)));
  }
  return true;
}

LabelledTable read_rows(RowSources& s, const std::vector<std::string>& head_columns, const fs::path& path,
                        const LogSink& log) {
  LabelledTable table;
  table.heads = s.heads.size();
  table.head_names = head_columns;
  std::unordered_map<std::string, std::uint32_t> scenes;
  io::CsvReader& lead = *s.readers.front();
  io::Progress progress("reading " + path.filename().string(), lead.file_size(), "bytes", log);
  auto finite = [](const Cell& c) {
    const double v = c.csv->number(c.column);
    if (!std::isfinite(v)) throw InputError(c.csv->where(c.column) + ": value must be finite");
    return v;
  };
  auto field = [](const Cell& c) { return c.csv->field(c.column); };
  while (next_row(s)) {
    // Invalid rows (failed pairs) are neither fitted nor scored; they are counted.
    if (s.valid && !io::is_valid_flag(field(*s.valid))) {
      ++table.invalid_excluded;
      continue;
    }
    const std::string scene(field(s.scene));
    auto [it, inserted] = scenes.emplace(scene, static_cast<std::uint32_t>(table.scene_names.size()));
    if (inserted) table.scene_names.push_back(scene);
    table.scene.push_back(it->second);
    table.range.push_back(finite(s.range));
    table.heading.push_back(finite(s.heading));
    table.heading_pred.push_back(finite(s.phi));
    for (const Cell& c : s.heads) table.candidates.push_back(finite(c));
    if (s.geo) table.distance_geo.push_back(finite(*s.geo));
    if (s.image_a && s.image_b) table.self_pair.push_back(is_self_pair(field(*s.image_a), field(*s.image_b)) ? 1 : 0);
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
  RowSources s;
  s.readers = {&features, &heading};
  for (auto& h : heads) s.readers.push_back(h.get());
  for (io::CsvReader* r : s.readers) s.manifest_index.push_back({r, r->require_column("manifest_index")});
  s.scene = {&features, features.require_column("scene_id")};
  s.range = {&features, features.require_column("range_num")};
  s.heading = {&features, features.require_column("heading_num")};
  s.phi = {&heading, heading.require_column(io::heading_column())};
  for (auto& h : heads) s.heads.push_back({h.get(), h->require_column("range_pred")});
  s.geo = optional_cell(heading, io::distance_geo_column());
  s.valid = optional_cell(features, "is_valid");
  s.image_a = optional_cell(features, "image_a");
  s.image_b = optional_cell(features, "image_b");
  return read_rows(s, head_columns, dir, log);
}

}  // namespace

LabelledTable read_labelled_table(const std::filesystem::path& path, const std::vector<std::string>& head_columns,
                                  const LogSink& log) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return read_job_folder(path, head_columns, log);
  io::CsvReader csv(path);
  RowSources s;
  s.readers = {&csv};
  s.scene = {&csv, csv.require_column("scene_id")};
  s.range = {&csv, csv.require_column("range_num")};
  s.heading = {&csv, csv.require_column("heading_num")};
  s.phi = {&csv, csv.require_column(io::heading_column())};
  for (const auto& name : head_columns) s.heads.push_back({&csv, csv.require_column(name)});
  // Optional: the geometric distance, the validity flag, the image ids (self-pairs).
  s.geo = optional_cell(csv, io::distance_geo_column());
  s.valid = optional_cell(csv, "is_valid");
  s.image_a = optional_cell(csv, "image_a");
  s.image_b = optional_cell(csv, "image_b");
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

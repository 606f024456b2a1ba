#include "rasr/io/feature_table.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <system_error>
#include <unordered_map>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/named_columns.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
using rasr::heads::Index;

float feature_value(std::string_view text) noexcept {
  float f = 0.0f;
  return float_feature_cell(text, f) ? f : 0.0f;
}

namespace {

struct Columns {
  std::vector<Index> features;
  std::vector<std::optional<std::size_t>> metadata;
  std::optional<std::size_t> is_valid;
};

Columns columns_of(const CsvReader& csv, const std::vector<std::string>& features,
                   const std::vector<std::string>& metadata) {
  Columns c;
  c.features = rasr::heads::map_features(features, csv.header(), csv.path().string());
  for (const auto& m : metadata) c.metadata.push_back(csv.column(m));
  c.is_valid = csv.column("is_valid");
  return c;
}

// Sizes a block's buffers once from its first row, so that they are not grown row by row: each
// growth re-allocates, copies and page-faults them again, a large share of rasr-heads' time.
// Capped, since a long first row need not mean long rows, and the buffers keep their capacity
// for the next blocks.
void reserve_block(RawFeatureBlock& raw, std::size_t row_bytes, std::size_t max_rows) {
  constexpr std::size_t kMaxBytes = std::size_t{64} << 20;
  const std::size_t rows = std::min(max_rows, kMaxBytes / std::max<std::size_t>(1, row_bytes + 1));
  // With room to spare: a block whose first row is a little longer must not re-allocate.
  if (raw.text.capacity() < row_bytes * rows) raw.text.reserve((row_bytes + row_bytes / 8) * rows);
  raw.cells.reserve(std::min(max_rows * 2 * raw.features, kMaxBytes / sizeof(std::uint32_t)));
}

}  // namespace

struct FeatureTableReader::State {
  std::vector<fs::path> files;
  std::vector<std::string> features;
  std::vector<std::string> metadata;
  std::size_t next_file = 0;
  std::unique_ptr<CsvReader> csv;
  Columns columns;
  std::uint64_t rows = 0, done_bytes = 0, total = 0;
  RawFeatureBlock raw;

  bool open_next() {
    if (csv) {
      done_bytes += csv->file_size();
      csv.reset();
    }
    if (next_file >= files.size()) return false;
    csv = std::make_unique<CsvReader>(files[next_file++]);
    columns = columns_of(*csv, features, metadata);
    return true;
  }
};

FeatureTableReader::FeatureTableReader(std::vector<fs::path> files, std::vector<std::string> feature_names)
    : state_(std::make_unique<State>()) {
  if (files.empty()) throw InvalidArgument("io::FeatureTableReader: no feature files given");
  state_->files = std::move(files);
  state_->features = std::move(feature_names);
  for (std::size_t i = 0; i < state_->files.size(); ++i) {
    CsvReader csv(state_->files[i]);  // throws InputError naming a missing/empty file
    (void)columns_of(csv, state_->features, {});
    if (i == 0) {
      for (const auto& m : head_metadata_columns()) {
        if (csv.column(m)) state_->metadata.push_back(m);
      }
    }
    state_->total += csv.file_size();
  }
}

FeatureTableReader::~FeatureTableReader() = default;
FeatureTableReader::FeatureTableReader(FeatureTableReader&&) noexcept = default;
FeatureTableReader& FeatureTableReader::operator=(FeatureTableReader&&) noexcept = default;

const std::vector<std::string>& FeatureTableReader::feature_names() const { return state_->features; }
const std::vector<std::string>& FeatureTableReader::metadata_columns() const { return state_->metadata; }
std::uint64_t FeatureTableReader::rows_read() const { return state_->rows; }
std::uint64_t FeatureTableReader::total_bytes() const { return state_->total; }
std::uint64_t FeatureTableReader::bytes_read() const {
  return state_->done_bytes + (state_->csv ? state_->csv->bytes_read() : 0);
}

bool FeatureTableReader::read_raw(std::size_t max_rows, RawFeatureBlock& raw) {
  State& s = *state_;
  const std::size_t nf = s.features.size();
  const std::size_t nm = s.metadata.size();
  raw.text.clear();
  raw.valid.clear();
  raw.metadata.resize(max_rows * nm);
  raw.metadata_width = nm;
  raw.features = nf;
  raw.first_row = s.rows;
  std::size_t r = 0;
  while (r < max_rows) {
    if (!s.csv && !s.open_next()) break;
    if (!s.csv->next()) {
      if (!s.open_next()) break;
      continue;
    }
    const CsvReader& csv = *s.csv;
    const Columns& c = s.columns;
    const bool valid = !c.is_valid || is_valid_flag(csv.field(*c.is_valid));
    raw.valid.push_back(valid ? 1 : 0);
    // The row's bytes are copied at once and its cells kept as offsets into them: one copy per
    // row instead of one per cell.
    const std::string_view row = csv.row_text();
    if (r == 0) reserve_block(raw, row.size(), max_rows);
    const std::size_t base = raw.text.size();
    if (valid) raw.text.append(row.data(), row.size());
    if (raw.text.size() > 0xffffffffu) {
      throw InvalidArgument("io::FeatureTableReader: block text over 4 GiB; read fewer rows at once");
    }
    // Sized up only past the previous block's rows: resize() zero-fills what it adds.
    const std::size_t at = r * 2 * nf;
    if (raw.cells.size() < at + 2 * nf) raw.cells.resize(at + 2 * nf);
    std::uint32_t* cell = raw.cells.data() + at;
    for (std::size_t j = 0; j < nf; ++j) {
      // Short rows fail here, naming file, row and column, even when the row is invalid.
      const std::string_view v = csv.field(static_cast<std::size_t>(c.features[j]));
      cell[2 * j] = valid ? static_cast<std::uint32_t>(base + static_cast<std::size_t>(v.data() - row.data())) : 0;
      cell[2 * j + 1] = valid ? static_cast<std::uint32_t>(v.size()) : 0;
    }
    for (std::size_t m = 0; m < nm; ++m) {
      std::string& dst = raw.metadata[r * nm + m];
      if (c.metadata[m]) {
        const std::string_view v = csv.field(*c.metadata[m]);
        dst.assign(v.data(), v.size());
      } else {
        dst.clear();
      }
    }
    ++r;
  }
  raw.metadata.resize(r * nm);
  raw.cells.resize(r * 2 * nf);
  s.rows += r;
  return r > 0;
}

void RawFeatureBlock::prepare(FeatureBlock& out) {
  out.values.resize(static_cast<Index>(rows()), static_cast<Index>(features));
  out.metadata.swap(metadata);
  out.metadata_width = metadata_width;
  out.first_row = first_row;
}

void RawFeatureBlock::convert(std::size_t r0, std::size_t r1, FeatureBlock& out) const {
  const std::size_t nf = features;
  for (std::size_t r = r0; r < r1; ++r) {
    float* row = out.values.data() + r * nf;
    if (!valid[r]) {
      std::fill(row, row + nf, 0.0f);
      continue;
    }
    const std::uint32_t* cell = cells.data() + 2 * r * nf;
    for (std::size_t j = 0; j < nf; ++j) row[j] = feature_value(std::string_view(text.data() + cell[2 * j], cell[2 * j + 1]));
  }
}

bool FeatureTableReader::read(std::size_t max_rows, FeatureBlock& block) {
  RawFeatureBlock& raw = state_->raw;  // reused: its buffers keep their capacity
  if (!read_raw(max_rows, raw)) {
    block.values.resize(0, static_cast<Index>(state_->features.size()));
    block.metadata.clear();
    return false;
  }
  raw.prepare(block);
  raw.convert(0, raw.rows(), block);
  return true;
}

FeatureBlock read_feature_table(const fs::path& file, const std::vector<std::string>& feature_names) {
  FeatureTableReader reader({file}, feature_names);
  FeatureBlock all, block;
  all.values.resize(0, static_cast<Index>(feature_names.size()));
  all.metadata_width = reader.metadata_columns().size();
  while (reader.read(4096, block)) {
    const Index r0 = all.values.rows();
    all.values.conservativeResize(r0 + block.rows(), Eigen::NoChange);
    all.values.middleRows(r0, block.rows()) = block.values;
    all.metadata.insert(all.metadata.end(), block.metadata.begin(), block.metadata.end());
  }
  return all;
}

// ------------------------------------------------------------------- the resumable writer

namespace {

// Bytes of `path` up to and including its last '\n': what a killed writer finished. Everything
// after it is a torn last line.
std::uint64_t complete_prefix(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot read " + path.string() + " to resume it");
  in.seekg(0, std::ios::end);
  std::uint64_t end = static_cast<std::uint64_t>(in.tellg());
  std::vector<char> chunk(1 << 16);
  while (end > 0) {
    const std::uint64_t start = end > chunk.size() ? end - chunk.size() : 0;
    in.seekg(static_cast<std::streamoff>(start));
    in.read(chunk.data(), static_cast<std::streamsize>(end - start));
    for (std::uint64_t i = end - start; i-- > 0;)
      if (chunk[i] == '\n') return start + i + 1;
    end = start;
  }
  return 0;
}

}  // namespace

std::uint64_t scan_resumable_table(const fs::path& path, const std::string& header,
                                   std::optional<std::size_t> feature_count, std::vector<std::size_t>& manifest_indices) {
  const std::uint64_t complete = complete_prefix(path);
  const std::string refuse = "cannot resume " + path.string() + ": ";
  {
    std::ifstream in(path, std::ios::binary);
    std::string first(header.size(), '\0');
    in.read(first.data(), static_cast<std::streamsize>(first.size()));
    first.resize(static_cast<std::size_t>(in.gcount()));
    // Killed while writing the header: nothing was finished, the table starts over.
    if (first.size() < header.size() && header.compare(0, first.size(), first) == 0) return 0;
    if (first != header) throw InputError(refuse + "its header is not this run's table header");
  }
  // Every finished row must read back as this writer wrote it; a table damaged before its last
  // line (a lost or overwritten block) is refused rather than extended around the hole.
  try {
    CsvReader csv(path);
    const std::size_t metadata = pair_leading_columns().size();
    auto numeric = [&](std::size_t column) {
      const std::string_view cell = csv.field(column);
      double v = 0;
      if (!cell.empty() && !try_parse_double(cell, v))
        throw InputError(fmt::format("{}: '{}' is not a number", csv.where(column), cell));
    };
    while (csv.bytes_read() < complete && csv.next()) {
      const std::string_view index_text = csv.field(0);
      std::size_t index = 0;
      const auto r = std::from_chars(index_text.data(), index_text.data() + index_text.size(), index);
      if (index_text.empty() || r.ec != std::errc() || r.ptr != index_text.data() + index_text.size())
        throw InputError(fmt::format("{}: '{}' is not a manifest index", csv.where(0), index_text));
      if (feature_count) {
        const std::string_view valid = csv.field(8);
        if (valid != "True" && valid != "False")
          throw InputError(fmt::format("{}: '{}' is not True or False", csv.where(8), valid));
        for (std::size_t c : {std::size_t{6}, std::size_t{7}, std::size_t{10}}) numeric(c);
        for (std::size_t c = 0; c < *feature_count; ++c) numeric(metadata + c);
      }
      manifest_indices.push_back(index);
    }
  } catch (const InputError& e) {
    throw InputError(refuse + "it is damaged before its last line (" + e.what() +
                     "); it was left as it is: move it away to start over");
  }
  return complete;
}

TableWriter::TableWriter(fs::path out, std::string header, bool resume)
    : TableWriter(std::move(out), std::move(header), resume, std::nullopt) {}

TableWriter::TableWriter(fs::path out, std::string header, bool resume, std::optional<std::size_t> feature_count)
    : out_(std::move(out)) {
  partial_ = out_;
  partial_ += ".partial";
  std::error_code ec;
  if (out_.has_parent_path()) fs::create_directories(out_.parent_path(), ec);
  // Resume from the .partial of a killed run, else from a finished table.
  fs::path source;
  if (resume) {
    if (fs::exists(partial_, ec)) source = partial_;
    else if (fs::exists(out_, ec)) source = out_;
  }
  if (!source.empty()) {
    const std::uint64_t complete = scan_resumable_table(source, header, feature_count, existing_);
    std::sort(existing_.begin(), existing_.end());
    existing_.erase(std::unique(existing_.begin(), existing_.end()), existing_.end());
    const std::uint64_t size = fs::file_size(source, ec);
    if (source == out_) {
      fs::rename(out_, partial_, ec);  // appended to under the temporary name, renamed back at commit
      if (ec) throw IoError(out_, ec.value(), "cannot reopen");
    }
    if (complete != size) fs::resize_file(partial_, complete, ec);  // drop a torn line
    if (ec) throw IoError(partial_, ec.value(), "cannot truncate");
  } else {
    fs::remove(partial_, ec);
  }
  file_ = std::fopen(partial_.c_str(), "ab");
  if (!file_) throw IoError(partial_, errno, "cannot write");
  std::fseek(file_, 0, SEEK_END);
  if (std::ftell(file_) == 0) {
    buffer_ = header;
    flush();
  }
}

bool TableWriter::has(std::size_t manifest_index) const {
  return std::binary_search(existing_.begin(), existing_.end(), manifest_index);
}

TableWriter::~TableWriter() {
  if (file_) {
    try {
      flush();  // complete rows only: the .partial stays resumable
    } catch (...) {
    }
    std::fclose(file_);
  }
}

void TableWriter::add_line(std::string_view line) {
  buffer_ += line;
  ++pending_rows_;
}

void TableWriter::flush() {
  if (!file_) throw Error(partial_.string() + " is already closed");
  if (!buffer_.empty()) {
    if (std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size() || std::fflush(file_) != 0)
      throw IoError(partial_, errno, "write failed");
    ::fsync(fileno(file_));
  }
  buffer_.clear();
  pending_rows_ = 0;
}

void TableWriter::commit() {
  flush();
  if (std::fclose(file_) != 0) {
    file_ = nullptr;
    throw IoError(partial_, errno, "close failed");
  }
  file_ = nullptr;
  std::error_code ec;
  fs::rename(partial_, out_, ec);
  if (ec) throw IoError(partial_, ec.value(), "cannot rename to " + out_.string());
  committed_ = true;
}

FeatureTableWriter::FeatureTableWriter(fs::path out, std::vector<std::string> feature_names, bool resume)
    : TableWriter(std::move(out), feature_table_header(feature_names), resume, feature_names.size()),
      names_(std::move(feature_names)) {}

TrainingTable read_training_table(const std::filesystem::path& path, const std::optional<std::vector<std::string>>& names,
                                  bool progress, const LogSink& log) {
  CsvReader csv(path);
  FeatureColumnsOptions options;
  options.names = names ? *names : training_feature_columns(csv.header(), path.string());
  options.non_finite = NonFinite::zero;
  const FeatureColumns features(csv, std::move(options));
  const Column range = require_column(csv, "range_num"), heading = require_column(csv, "heading_num");
  const std::optional<Column> valid = optional_column(csv, "is_valid"), scene = optional_column(csv, "scene_id");
  TrainingTable t;
  t.names = features.names();
  const std::size_t f = t.names.size();
  std::unordered_map<std::string, std::uint32_t> scenes;
  Progress bar("reading " + path.filename().string(), csv.file_size(), "bytes", log);
  while (csv.next()) {
    t.range.push_back(static_cast<float>(range.finite()));
    t.heading.push_back(static_cast<float>(heading.finite()));
    t.valid.push_back(valid ? is_valid_flag(valid->text()) : 1);
    std::uint32_t s = 0;
    if (scene) s = scenes.emplace(std::string(scene->text()), static_cast<std::uint32_t>(scenes.size())).first->second;
    t.scene.push_back(s);
    t.x.resize(t.x.size() + f);
    features.parse(t.x.data() + t.x.size() - f);  // NonFinite::zero keeps every row
    if (progress && (t.rows() & 0x3ff) == 0) bar.update(csv.bytes_read());
  }
  if (progress) {
    bar.update(csv.file_size());
    bar.finish();
  }
  if (t.rows() == 0) throw InputError(path.string() + ": no data rows");
  return t;
}

void write_head_predictions(const std::filesystem::path& path, const float* range_pred, std::size_t rows) {
  CsvFile file(path);
  std::string lines = csv_header({"row", "range_pred"}, LineEnd::lf);
  for (std::size_t i = 0; i < rows; ++i) {
    CsvLine<std::string>(lines, LineEnd::lf).integer(static_cast<long long>(i)).fixed(range_pred[i], 6).end();
    file.write_if_large(lines);
  }
  file.write_all(lines);
  file.commit();
}

}  // namespace rasr::io

#include "rasr/io/feature_table.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
using rasr::heads::Index;

float feature_value(std::string_view text) noexcept {
  double v = 0.0;
  if (!try_parse_double(text, v) || !std::isfinite(v)) return 0.0f;
  // A finite double beyond float's range would become inf here: it is not finite either.
  const float f = static_cast<float>(v);
  return std::isfinite(f) ? f : 0.0f;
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

// Sizes a block's buffers once from its first row, so that they are not grown (re-allocated,
// copied and page-faulted again) row by row: that was a third of rasr-heads' time on a 20k-row
// table. Capped, since a long first row need not mean long rows, and the buffers keep their
// capacity for the next blocks.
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

}  // namespace rasr::io

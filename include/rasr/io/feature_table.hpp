#pragma once
// Feature CSVs for the distance heads: rows of the 422 named descriptor values (plus metadata),
// read in blocks of float32 rows in the order a head asks for, with the reference semantics:
// - columns are found by name, in any file column order; a missing one is a rasr::InputError
//   naming the file and the first missing names;
// - a cell that is empty, unparsable or not finite is 0;
// - a row whose is_valid is not 1/true/yes (any case) is all zeros (no is_valid column: valid).
// Several files read as one table, in the order given. The reader streams: memory is one block.
// Beside the reader, its writer: the resumable TableWriter (rasr-extract's FeatureTableWriter)
// that appends blocks to a .partial file and renames it when done.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/heads.hpp"
#include "rasr/log.hpp"
#include "rasr/io/pair_table.hpp"  // is_valid_flag

namespace rasr::io {

// The metadata columns carried into head outputs when present, in output order: the pair
// table's metadata (pair_metadata_columns()).
inline const std::vector<std::string>& head_metadata_columns() { return pair_metadata_columns(); }

// Python float() of the text rounded to float32; 0 when it does not parse or is not finite, as a
// double or once rounded (a value beyond float's range): io::float_feature_cell, the cell rule
// the training table (read_training_table) shares.
float feature_value(std::string_view text) noexcept;

struct FeatureBlock {
  rasr::heads::Matrix<float> values;  // rows x features, in the requested feature order
  std::vector<std::string> metadata;  // rows x metadata columns, row-major ("" when absent)
  std::size_t metadata_width = 0;
  std::uint64_t first_row = 0;        // 0-based index of the first row in the whole table

  rasr::heads::Index rows() const { return values.rows(); }
  const std::string& meta(rasr::heads::Index row, std::size_t column) const {
    return metadata[static_cast<std::size_t>(row) * metadata_width + column];
  }
};

// A block of rows as text: the feature cells of each row, not yet converted. Reading (one
// thread, sequential) and converting (any number of threads over disjoint rows) are separate so
// that a pipeline can spread the conversion, the costly part, over cores.
struct RawFeatureBlock {
  std::string text;                  // the valid rows' bytes, concatenated
  std::vector<std::uint32_t> cells;  // rows x features x (offset into text, length), row-major
  std::vector<unsigned char> valid;  // per row: is_valid flag
  std::vector<std::string> metadata; // rows x metadata columns, row-major
  std::size_t metadata_width = 0;
  std::size_t features = 0;
  std::uint64_t first_row = 0;

  std::size_t rows() const { return valid.size(); }
  // Converts rows [r0, r1) into out.values (sized by prepare()); thread-safe for disjoint ranges.
  void convert(std::size_t r0, std::size_t r1, FeatureBlock& out) const;
  // Sizes `out` for this block and moves the metadata into it.
  void prepare(FeatureBlock& out);
};

class FeatureTableReader {
 public:
  // Checks every file's header up front (missing files or columns fail before any work).
  FeatureTableReader(std::vector<std::filesystem::path> files, std::vector<std::string> feature_names);
  ~FeatureTableReader();
  FeatureTableReader(FeatureTableReader&&) noexcept;
  FeatureTableReader& operator=(FeatureTableReader&&) noexcept;

  const std::vector<std::string>& feature_names() const;
  // head_metadata_columns() present in the first file (the reference's rule).
  const std::vector<std::string>& metadata_columns() const;

  // Reads up to max_rows rows into `block` (resized); false once the table is exhausted.
  bool read(std::size_t max_rows, FeatureBlock& block);
  // The same rows as text, for converting elsewhere (RawFeatureBlock::convert).
  bool read_raw(std::size_t max_rows, RawFeatureBlock& raw);

  std::uint64_t rows_read() const;
  std::uint64_t bytes_read() const;   // over all files, for progress
  std::uint64_t total_bytes() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Reads a whole (small) table at once.
FeatureBlock read_feature_table(const std::filesystem::path& file,
                                const std::vector<std::string>& feature_names);

// A labelled feature table read whole for head training: the columns `names` (none:
// training_feature_columns() of the header), the labels, the is_valid flags and scene ids (0..,
// in order of first appearance; all 0 without a scene_id column). Its columns are found and its
// cells parsed by io::FeatureColumns under NonFinite::zero: the values FeatureTableReader gives
// the trained head at inference (feature_value).
struct TrainingTable {
  std::vector<std::string> names;
  std::vector<float> x;  // rows x names, each cell as feature_value reads it
  std::vector<float> range, heading;
  std::vector<char> valid;
  std::vector<std::uint32_t> scene;
  std::size_t rows() const { return range.size(); }
};

// Throws rasr::InputError naming the file, row and column of a label (range_num, heading_num)
// that is not a finite number, naming the file and the missing names of a table without one of
// the `names`, and for a table without data rows.
TrainingTable read_training_table(const std::filesystem::path& path,
                                  const std::optional<std::vector<std::string>>& names, bool progress,
                                  const LogSink& log = {});

// A trained head's predictions on its training table: row,range_pred (%.6f), LF lines.
void write_head_predictions(const std::filesystem::path& path, const float* range_pred, std::size_t rows);

// The feature table: the pair table (rasr/io/pair_table.hpp: its columns, row and line writer)
// as rasr-extract writes it, resumable.

using FeatureRow = PairRow;

// Checks a table that a killed run left (or a finished one) before it is extended: the header
// must be `header`, and every row up to the last newline must have the table's fields and a
// manifest index; for a feature table (`feature_count` given) also True/False and numbers where
// numbers belong; the manifest indices are
// appended to `manifest_indices`. Returns the bytes up to that last newline (a torn last line
// after it is dropped). Throws rasr::InputError naming the file, row, line and column of a
// damaged row; the file is not changed.
std::uint64_t scan_resumable_table(const std::filesystem::path& path, const std::string& header,
                                   std::optional<std::size_t> feature_count,
                                   std::vector<std::size_t>& manifest_indices);

// Appends rows to a CSV table keyed by its first column (manifest_index) in blocks, never
// leaving a torn file behind.
//
// Rows go to "<out>.partial"; flush() appends the pending block and syncs it to disk; commit()
// renames the finished table onto <out>. A run that is killed leaves the .partial file holding
// every flushed block; reopening with `resume` continues it (or a finished <out>), dropping a
// torn last line, and reports the manifest indices already there.
class TableWriter {
 public:
  // `header` is the first line, line end included. Throws rasr::InputError naming the file when
  // a table to resume has another header.
  TableWriter(std::filesystem::path out, std::string header, bool resume);
  virtual ~TableWriter();
  TableWriter(const TableWriter&) = delete;
  TableWriter& operator=(const TableWriter&) = delete;

  // Manifest indices already in the table (resume only), ascending and unique.
  const std::vector<std::size_t>& existing() const noexcept { return existing_; }
  bool has(std::size_t manifest_index) const;
  // One whole line, line end included, starting with the manifest_index.
  void add_line(std::string_view line);
  std::size_t pending() const noexcept { return pending_rows_; }
  void flush();
  void commit();
  const std::filesystem::path& out_path() const noexcept { return out_; }
  const std::filesystem::path& partial_path() const noexcept { return partial_; }

 protected:
  // A feature table: resuming checks its rows' cells as well (scan_resumable_table).
  TableWriter(std::filesystem::path out, std::string header, bool resume, std::optional<std::size_t> feature_count);

 private:
  std::filesystem::path out_, partial_;
  std::vector<std::size_t> existing_;  // 8 bytes a row: millions of rows stay cheap
  std::string buffer_;
  std::size_t pending_rows_ = 0;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

// The feature table of rasr-extract on a TableWriter.
class FeatureTableWriter : public TableWriter {
 public:
  FeatureTableWriter(std::filesystem::path out, std::vector<std::string> feature_names, bool resume);
  void add(const FeatureRow& row) { add_line(feature_table_line(row, names_.size())); }
  std::size_t feature_count() const noexcept { return names_.size(); }

 private:
  std::vector<std::string> names_;
};

}  // namespace rasr::io

#include "rasr/batch/calibrate_files.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/pair_table.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/io/result_txt.hpp"
#include "rasr/formats/zip_writer.hpp"
#include "rasr/parallel.hpp"

namespace rasr::batch {
using namespace rasr::io;  // moved from io: the engine reads and writes through io throughout
namespace fs = std::filesystem;
namespace {

// Columns the reference copies from the inputs into distance_col.csv / heading_col.csv: the
// pair table's metadata.
const std::vector<std::string>& kMetadataColumns = pair_metadata_columns();
constexpr std::size_t kMetadataCount = 6;
// Columns that identify a row (the first three); aligned files must agree on them.
constexpr std::size_t kIdentityColumns = 3;
constexpr std::size_t kAbsent = static_cast<std::size_t>(-1);

struct Input {
  CsvReader reader;
  std::array<std::size_t, kMetadataCount> meta{};
  std::size_t value = 0;

  Input(const fs::path& path, const std::string& value_column) : reader(path) {
    for (std::size_t i = 0; i < kMetadataColumns.size(); ++i) meta[i] = reader.column(kMetadataColumns[i]).value_or(kAbsent);
    value = reader.require_column(value_column);
  }
  std::string_view meta_field(std::size_t i) const { return meta[i] == kAbsent ? std::string_view() : reader.field(meta[i]); }
  bool has(std::size_t i) const { return meta[i] != kAbsent; }
  bool self_pair() const {
    // image_a / image_b are the 5th and 6th metadata columns.
    return has(4) && has(5) && is_self_pair(reader.field(meta[4]), reader.field(meta[5]));
  }
};

using Line = CsvLine<fmt::memory_buffer>;

// distance_col.csv / heading_col.csv: the metadata columns the input has, then the value column,
// CRLF lines (the reference's csv module).
void append_header(fmt::memory_buffer& out, const Input& input, std::string_view value_column) {
  Line line(out, LineEnd::crlf);
  for (std::size_t i = 0; i < kMetadataColumns.size(); ++i) {
    if (input.has(i)) line.text(kMetadataColumns[i]);
  }
  line.text(value_column).end();
}

template <class Buffer>
void add_metadata(CsvLine<Buffer>& line, const Input& input) {
  for (std::size_t i = 0; i < kMetadataColumns.size(); ++i) {
    if (input.has(i)) line.text(input.reader.field(input.meta[i]));
  }
}

// Parses text that this file itself formatted; it is always a valid number.
double reparse(std::string_view text) {
  double value = 0;
  try_parse_double(text, value);
  return value;
}

void flush_if_large(fmt::memory_buffer& buffer, CsvFile& file) {
  if (buffer.size() >= (std::size_t{1} << 20)) {
    file.write(buffer.data(), buffer.size());
    buffer.clear();
  }
}

}  // namespace

namespace {

// One block of rows handed from the head reader to the heading/result writer.
struct Block {
  std::size_t first_row = 0;
  std::vector<double> distance;  // as written in distance_col.csv (%.9f, parsed back)
  std::vector<char> self_pair;
  std::string ids;               // the identity fields of each row, '\0'-separated
  // With the protocol decoder, which needs the heading, the writer finishes the distances:
  std::vector<double> continuous;  // the regime's affine distance before the snap
  std::string distance_meta;       // each row's distance_col.csv metadata prefix, '\0'-ended
  bool last = false;
};

constexpr std::size_t kBlockRows = 16384;

// A small bounded queue between the pipeline's threads; close() wakes everyone (used on errors).
template <class T>
class Channel {
 public:
  explicit Channel(std::size_t capacity) : capacity_(capacity) {}
  bool push(T item) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [&] { return closed_ || items_.size() < capacity_; });
    if (closed_) return false;
    items_.push_back(std::move(item));
    not_empty_.notify_one();
    return true;
  }
  bool pop(T& item) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_empty_.wait(lock, [&] { return closed_ || !items_.empty(); });
    if (items_.empty()) return false;
    item = std::move(items_.front());
    items_.pop_front();
    not_full_.notify_one();
    return true;
  }
  // No more items; pops drain what is queued, then fail.
  void finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }
  // Abandon: drop queued items too.
  void abort() {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    items_.clear();
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable not_empty_, not_full_;
  std::deque<T> items_;
  std::size_t capacity_;
  bool closed_ = false;
};

std::string_view next_id(const std::string& ids, std::size_t& pos) {
  const std::size_t end = ids.find('\0', pos);
  const std::string_view id(ids.data() + pos, end - pos);
  pos = end + 1;
  return id;
}


// Stage 1: open every input and check that the calibration can read them.
struct Inputs {
  std::vector<std::unique_ptr<Input>> heads;
  std::unique_ptr<Input> heading;
};

Inputs open_inputs(const Calibration& calibration, const CalibrateFilesOptions& options) {
  const std::size_t heads = calibration.heads();
  if (options.head_csvs.size() != heads) {
    throw InvalidArgument(fmt::format("the calibration expects {} head CSVs, got {}", heads, options.head_csvs.size()));
  }
  Inputs inputs;
  for (const auto& path : options.head_csvs) inputs.heads.push_back(std::make_unique<Input>(path, options.value_column));
  inputs.heading = std::make_unique<Input>(options.heading_csv, options.heading_column);
  return inputs;
}

// Stage 2: reads the aligned head CSVs a block at a time, checks that their rows name the same
// pair, and stacks and calibrates each row's candidates. Without the decoder it also writes
// distance_col.csv (the distances do not depend on the heading).
class BlockCalibrator {
 public:
  BlockCalibrator(const Calibration& calibration, const CalibrateFilesOptions& options, Inputs& inputs,
                  CsvFile& distance_file)
      : calibration_(calibration), options_(options), heads_(inputs.heads), distance_file_(distance_file),
        decoding_(calibration.decoder().enabled()), candidates_(heads_.size()) {
    if (!decoding_) append_header(distance_out_, *heads_[0], "range_pred");
  }

  // Fills `block` with up to kBlockRows rows; marks it last when the head CSVs ended.
  void calibrate_block(Block& block) {
    block = Block{};
    block.first_row = row_;
    while (block.distance.size() < kBlockRows) {
      if (!next_row()) {
        block.last = true;
        break;
      }
      calibrate_row(block);
      ++row_;
      flush_if_large(distance_out_, distance_file_);
      if ((row_ & 0xFFFF) == 0 && options_.progress) progress_.update(row_);
    }
  }

  // The rest of distance_col.csv, once every block is through.
  void finish() { distance_file_.write(distance_out_.data(), distance_out_.size()); }
  std::size_t rows() const { return row_; }
  Progress& progress() { return progress_; }

 private:
  // Advances every head CSV; false when all ended together, throws when only some did.
  bool next_row() {
    const std::size_t heads = heads_.size();
    std::size_t ended = 0;
    for (auto& input : heads_) ended += input->reader.next() ? 0 : 1;
    if (ended == heads) return false;
    if (ended != 0) {
      // Name the first file that ended and the first that goes on.
      std::size_t short_file = heads, long_file = heads;
      for (std::size_t h = heads; h-- > 0;) (heads_[h]->reader.row_number() > row_ ? long_file : short_file) = h;
      throw InputError(fmt::format("head CSV row count mismatch: {} ends after {} data rows, but {} goes on",
                                   options_.head_csvs[short_file].string(), row_, heads_[long_file]->reader.where()));
    }
    // Aligned rows must name the same pair.
    const Input& base = *heads_[0];
    for (std::size_t h = 1; h < heads; ++h) {
      for (std::size_t k = 0; k < kIdentityColumns; ++k) {
        if (heads_[h]->meta_field(k) != base.meta_field(k)) {
          throw InputError(fmt::format("{}: metadata mismatch: {} is '{}' here but '{}' in {}",
                                       heads_[h]->reader.where(heads_[h]->has(k) ? heads_[h]->meta[k] : 0),
                                       kMetadataColumns[k], heads_[h]->meta_field(k), base.meta_field(k),
                                       base.reader.where(base.has(k) ? base.meta[k] : 0)));
        }
      }
    }
    return true;
  }

  void calibrate_row(Block& block) {
    const Input& base = *heads_[0];
    for (std::size_t h = 0; h < heads_.size(); ++h) {
      candidates_[h] = heads_[h]->reader.number(heads_[h]->value);
      if (!std::isfinite(candidates_[h])) {
        throw InputError(fmt::format("{}: '{}' is not finite", heads_[h]->reader.where(heads_[h]->value),
                                     heads_[h]->reader.field(heads_[h]->value)));
      }
    }
    const Span<double> row_candidates(candidates_);
    const double distance = calibration_.released_distance(row_candidates);
    if (!std::isfinite(distance)) {
      throw InputError(fmt::format("{}: the candidates give a non-finite distance", base.reader.where()));
    }
    if (decoding_) {
      block.distance.push_back(distance);
      block.continuous.push_back(calibration_.continuous_distance(row_candidates));
      CsvLine<std::string> meta(block.distance_meta, LineEnd::crlf);  // the cells only, no line end
      add_metadata(meta, base);
      block.distance_meta.push_back('\0');
    } else {
      Line line(distance_out_, LineEnd::crlf);
      add_metadata(line, base);
      const std::string_view distance_text = fixed9_(distance);
      line.raw(distance_text).end();
      block.distance.push_back(reparse(distance_text));
    }
    block.self_pair.push_back(base.self_pair() ? 1 : 0);
    for (std::size_t k = 0; k < kIdentityColumns; ++k) {
      const std::string_view id = base.meta_field(k);
      block.ids.append(id.data(), id.size());
      block.ids.push_back('\0');
    }
  }

  const Calibration& calibration_;
  const CalibrateFilesOptions& options_;
  std::vector<std::unique_ptr<Input>>& heads_;
  CsvFile& distance_file_;
  const bool decoding_;
  std::vector<double> candidates_;
  fmt::memory_buffer distance_out_;
  CachedFixed fixed9_{9};  // released distances are snapped: their texts repeat
  Progress progress_{"rasr-calibrate", options_.expected_rows.value_or(0), "rows", options_.log};
  std::size_t row_ = 0;
};

// Stage 3: reads the heading CSV alongside the blocks, checks its alignment with the head CSVs
// and writes heading_col.csv and result.txt (and, with the decoder, distance_col.csv). Each
// finished part of result.txt also goes to `zip_chunks` for stage 4.
class OutputWriter {
 public:
  OutputWriter(const Calibration& calibration, const CalibrateFilesOptions& options, Inputs& inputs,
               CsvFile& distance_file, CsvFile& heading_file, CsvFile& result_file,
               Channel<std::string>* zip_chunks)
      : calibration_(calibration), options_(options), heading_input_(*inputs.heading), distance_file_(distance_file),
        heading_file_(heading_file), result_file_(result_file), zip_chunks_(zip_chunks),
        decoding_(calibration.decoder().enabled()) {
    append_header(heading_out_, heading_input_, options.heading_column);
    if (decoding_) append_header(decoded_distance_out_, *inputs.heads[0], "range_pred");
  }

  void write_outputs(Block& block) {
    std::size_t id_pos = 0, meta_pos = 0;
    for (std::size_t i = 0; i < block.distance.size(); ++i) write_row(block, i, id_pos, meta_pos);
    heading_rows_ = block.first_row + block.distance.size();
    flush_if_large(heading_out_, heading_file_);
    if (decoding_) flush_if_large(decoded_distance_out_, distance_file_);
    if (result_out_.size() >= (std::size_t{1} << 20) || block.last) flush_result();
    if (block.last && heading_input_.reader.next()) {
      throw InputError(fmt::format("heading/distance row mismatch: {}: an extra row beyond the {} data rows of the "
                                   "head CSVs", heading_input_.reader.where(), heading_rows_));
    }
  }

  void finish() {
    heading_file_.write(heading_out_.data(), heading_out_.size());
    if (decoding_) distance_file_.write(decoded_distance_out_.data(), decoded_distance_out_.size());
    if (result_out_.size()) flush_result();
  }

  std::size_t self_pairs() const { return self_pairs_; }

 private:
  void write_row(Block& block, std::size_t i, std::size_t& id_pos, std::size_t& meta_pos) {
    const std::size_t row = block.first_row + i;
    if (!heading_input_.reader.next()) {
      throw InputError(fmt::format("heading/distance row mismatch: {} ends after {} data rows (line {}), the head "
                                   "CSVs go on to row {}", options_.heading_csv.string(), row,
                                   heading_input_.reader.line_number(), row + 1));
    }
    for (std::size_t k = 0; k < kIdentityColumns; ++k) {
      const std::string_view id = next_id(block.ids, id_pos);
      if (heading_input_.has(k) && !id.empty() && id != heading_input_.meta_field(k)) {
        throw InputError(fmt::format("{}: metadata mismatch: {} is '{}' here but '{}' in row {} of the head CSVs",
                                     heading_input_.reader.where(heading_input_.meta[k]), kMetadataColumns[k],
                                     heading_input_.meta_field(k), id, row + 1));
      }
    }
    const double phi = heading_input_.reader.number(heading_input_.value);
    if (!std::isfinite(phi)) {
      throw InputError(fmt::format("{}: '{}' is not finite", heading_input_.reader.where(heading_input_.value),
                                   heading_input_.reader.field(heading_input_.value)));
    }
    double heading = calibration_.heading(phi);
    if (!std::isfinite(heading)) {
      throw InputError(fmt::format("{}: heading is not finite", heading_input_.reader.where(heading_input_.value)));
    }
    if (decoding_) {
      // The decoder picks the (heading, distance) label jointly; the released snaps are its fallback.
      const auto decoded = calibration_.decoder().protocol.decode(calibration_.continuous_heading(phi),
                                                                  block.continuous[i], heading, block.distance[i]);
      heading = decoded.heading;
      const std::string_view meta = next_id(block.distance_meta, meta_pos);
      const std::string_view distance_text = fixed9_(decoded.distance);
      Line(decoded_distance_out_, LineEnd::crlf).cells(meta).raw(distance_text).end();
      block.distance[i] = reparse(distance_text);
    }
    Line line(heading_out_, LineEnd::crlf);
    add_metadata(line, heading_input_);
    const std::string heading_text(fixed6_(heading));
    line.raw(heading_text).end();
    if (block.self_pair[i] || heading_input_.self_pair()) {
      append_result_line(result_out_, "0.000000", "0.000000");  // the same view: the zero command
      ++self_pairs_;
    } else {
      // heading_col.csv holds %.6f already, so its text is the result's heading field.
      append_result_line(result_out_, heading_text, fixed6_(block.distance[i]));
    }
  }

  void flush_result() {
    result_file_.write(result_out_.data(), result_out_.size());
    if (zip_chunks_) zip_chunks_->push(std::string(result_out_.data(), result_out_.size()));
    result_out_.clear();
  }

  const Calibration& calibration_;
  const CalibrateFilesOptions& options_;
  Input& heading_input_;
  CsvFile &distance_file_, &heading_file_, &result_file_;
  Channel<std::string>* zip_chunks_;
  const bool decoding_;
  fmt::memory_buffer heading_out_, result_out_, decoded_distance_out_;
  // The outputs are snapped to grids: their texts repeat, and the caches format each once.
  CachedFixed fixed6_{6}, fixed9_{9};
  std::size_t heading_rows_ = 0, self_pairs_ = 0;
};

// Stage 4: deflates result.txt into result.zip as its parts arrive.
void package_zip(Channel<std::string>& chunks, formats::ZipEntryWriter& zip) {
  std::string chunk;
  while (chunks.pop(chunk)) zip.write(chunk);
}

}  // namespace

ExpectedCounts expected_counts(const CalibrateFilesOptions& options, std::size_t rows) {
  ExpectedCounts c{options.expected_rows, options.expected_self_pairs, false};
  if (!c.rows && !c.self_pairs && options.official_counts && rows >= kOfficialRecognitionRows) {
    c = {kOfficialTestRows, kOfficialTestSelfPairs, true};
  }
  return c;
}

CalibrateFilesReport calibrate_files(const Calibration& calibration, const CalibrateFilesOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  Inputs inputs = open_inputs(calibration, options);

  CalibrateFilesReport report;
  report.distance_csv = options.out_dir / "distance_col.csv";
  report.heading_csv = options.out_dir / "heading_col.csv";
  report.result_txt = options.out_dir / "result.txt";
  report.result_zip = options.out_dir / "result.zip";
  CsvFile distance_file(report.distance_csv);
  CsvFile heading_file(report.heading_csv);
  CsvFile result_file(report.result_txt);

  // The stages run concurrently (parallel_for, one thread each): the writer writes the outputs
  // (stage 3), the calibrator calibrates blocks (stage 2), the zip stage deflates result.txt as
  // it grows (stage 4). A failing stage aborts both channels, so every stage stops; the error
  // rethrown is the first by that order (the writer's row mismatch explains the others').
  Channel<Block> blocks(4);
  Channel<std::string> zip_chunks(64);
  std::optional<formats::ZipEntryWriter> zip;
  if (options.write_zip) zip.emplace(report.result_zip, "result.txt");
  try {
    // Built before the stages start, so the headers go out even when the inputs are empty.
    OutputWriter output(calibration, options, inputs, distance_file, heading_file, result_file,
                        zip ? &zip_chunks : nullptr);
    BlockCalibrator calibrator(calibration, options, inputs, distance_file);
    const auto writer = [&] {
      Block block;
      while (blocks.pop(block)) output.write_outputs(block);
      output.finish();
      zip_chunks.finish();
    };
    const auto calibrate = [&] {
      for (bool more = true; more;) {
        Block block;
        calibrator.calibrate_block(block);
        const bool last = block.last;
        more = blocks.push(std::move(block)) && !last;  // false once aborted
      }
      blocks.finish();
    };
    const auto packager = [&] { package_zip(zip_chunks, *zip); };
    parallel_for(zip ? 3 : 2, 3, [&](std::size_t stage, unsigned) {
      try {
        stage == 0 ? writer() : stage == 1 ? calibrate() : packager();
      } catch (...) {
        blocks.abort();
        zip_chunks.abort();
        throw;
      }
    });
    const std::size_t rows = calibrator.rows();
    report.self_pairs = output.self_pairs();
    const ExpectedCounts expected = expected_counts(options, rows);
    const std::string why =
        expected.official ? fmt::format(" (inputs of {} rows or more are taken as PairUAV's official test split: pass "
                                        "--expected-rows for another split, or --no-expected-counts)",
                                        kOfficialRecognitionRows)
                          : std::string();
    if (expected.rows && rows != *expected.rows) {
      throw InputError(fmt::format("row count mismatch: {} has {} rows, expected {}{}", options.head_csvs[0].string(),
                                   rows, *expected.rows, why));
    }
    if (expected.self_pairs && report.self_pairs != *expected.self_pairs) {
      throw InputError(fmt::format("self-pair count mismatch: {} rows have the same image twice, expected {}{}",
                                   report.self_pairs, *expected.self_pairs, why));
    }
    calibrator.finish();
    report.rows = rows;
    // Everything is complete under temporary names; only now do the outputs appear.
    // The archive first: its commit still deflates the last bytes, the likeliest step to fail.
    if (zip) zip->commit();
    distance_file.commit();
    heading_file.commit();
    result_file.commit();
    if (options.progress) {
      calibrator.progress().update(rows);
      calibrator.progress().finish();
    }
  } catch (...) {
    zip.reset();  // removes the archive's temporary
    throw;
  }
  report.seconds = seconds_since(start);
  return report;
}

}  // namespace rasr::batch

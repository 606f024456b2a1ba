#include "rasr/io/calibrate_files.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/formats/zip_writer.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
namespace {

// Columns the reference copies from the inputs into distance_col.csv / heading_col.csv.
constexpr std::array<std::string_view, 6> kMetadataColumns = {"manifest_index", "scene_id", "pair_id",
                                                              "json_rel_path",  "image_a",  "image_b"};
// Columns that identify a row; aligned files must agree on them.
constexpr std::size_t kIdentityColumns = 3;
constexpr std::size_t kAbsent = static_cast<std::size_t>(-1);

struct Input {
  CsvReader reader;
  std::array<std::size_t, kMetadataColumns.size()> meta{};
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

// Python's csv module (QUOTE_MINIMAL) quotes fields holding a delimiter, quote or line break;
// the common unquoted case is appended without a temporary string.
void append_csv_field(fmt::memory_buffer& out, std::string_view field) {
  if (field.find_first_of(",\"\r\n") == std::string_view::npos) {
    out.append(field.data(), field.data() + field.size());
    return;
  }
  const std::string quoted = csv_field(field);
  out.append(quoted.data(), quoted.data() + quoted.size());
}

void append_header(fmt::memory_buffer& out, const Input& input, std::string_view value_column) {
  for (std::size_t i = 0; i < kMetadataColumns.size(); ++i) {
    if (!input.has(i)) continue;
    out.append(kMetadataColumns[i].data(), kMetadataColumns[i].data() + kMetadataColumns[i].size());
    out.push_back(',');
  }
  out.append(value_column.data(), value_column.data() + value_column.size());
  out.append(std::string_view("\r\n"));
}

void append_metadata(fmt::memory_buffer& out, const Input& input) {
  for (std::size_t i = 0; i < kMetadataColumns.size(); ++i) {
    if (!input.has(i)) continue;
    append_csv_field(out, input.reader.field(input.meta[i]));
    out.push_back(',');
  }
}

// Parses text that this file itself formatted; it is always a valid number.
double reparse(std::string_view text) {
  double value = 0;
  try_parse_double(text, value);
  return value;
}
double reparse(const char* begin, const char* end) { return reparse(std::string_view(begin, static_cast<std::size_t>(end - begin))); }

void append(fmt::memory_buffer& out, std::string_view text) { out.append(text.data(), text.data() + text.size()); }

void flush_if_large(fmt::memory_buffer& buffer, formats::AtomicFile& file) {
  if (buffer.size() >= (std::size_t{1} << 20)) {
    file.write(buffer.data(), buffer.size());
    buffer.clear();
  }
}

}  // namespace

std::string format_result_line(double heading_deg, double distance_m) {
  char text[kFixedChars];
  const double distance = reparse(text, format_fixed(text, distance_m, 9));
  const double heading = reparse(text, format_fixed(text, heading_deg, 6));
  std::string line(text, format_fixed(text, heading, 6));
  line.push_back(' ');
  line.append(text, format_fixed(text, distance, 6));
  return line;
}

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
    finished_ = true;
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
  bool closed_ = false, finished_ = false;
};

std::string_view next_id(const std::string& ids, std::size_t& pos) {
  const std::size_t end = ids.find('\0', pos);
  const std::string_view id(ids.data() + pos, end - pos);
  pos = end + 1;
  return id;
}

}  // namespace

CalibrateFilesReport calibrate_files(const Calibration& calibration, const CalibrateFilesOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const std::size_t heads = calibration.heads();
  if (options.head_csvs.size() != heads) {
    throw InvalidArgument(fmt::format("the calibration expects {} head CSVs, got {}", heads, options.head_csvs.size()));
  }
  std::vector<std::unique_ptr<Input>> inputs;
  for (const auto& path : options.head_csvs) inputs.push_back(std::make_unique<Input>(path, options.value_column));
  Input heading_input(options.heading_csv, options.heading_column);

  CalibrateFilesReport report;
  report.distance_csv = options.out_dir / "distance_col.csv";
  report.heading_csv = options.out_dir / "heading_col.csv";
  report.result_txt = options.out_dir / "result.txt";
  report.result_zip = options.out_dir / "result.zip";
  formats::AtomicFile distance_file(report.distance_csv);
  formats::AtomicFile heading_file(report.heading_csv);
  formats::AtomicFile result_file(report.result_txt);

  // Three stages run concurrently: (1) this thread reads the head CSVs, stacks and calibrates the
  // distances and writes distance_col.csv; (2) a writer reads the heading CSV, checks alignment
  // and writes heading_col.csv and result.txt; (3) a zip thread deflates result.txt as it grows.
  Channel<Block> blocks(4);
  Channel<std::string> zip_chunks(64);
  std::optional<formats::ZipEntryWriter> zip;
  std::exception_ptr writer_error, zip_error;
  std::atomic<bool> failed{false};
  std::thread zip_thread;
  if (options.write_zip) {
    zip.emplace(report.result_zip, "result.txt");
    zip_thread = std::thread([&] {
      try {
        std::string chunk;
        while (zip_chunks.pop(chunk)) zip->write(chunk);
      } catch (...) {
        zip_error = std::current_exception();
        failed = true;
        zip_chunks.abort();
        blocks.abort();
      }
    });
  }

  // The protocol decoder needs each row's heading, so distance_col.csv is then written by the
  // writer stage (which reads the headings) instead of this thread.
  const bool decoding = calibration.decoder().enabled();
  std::size_t heading_rows = 0;
  std::thread writer([&] {
    try {
      fmt::memory_buffer heading_out, result_out, decoded_distance_out;
      append_header(heading_out, heading_input, options.heading_column);
      if (decoding) append_header(decoded_distance_out, *inputs[0], "range_pred");
      // The outputs are snapped to grids: their texts repeat, and the caches format each once.
      CachedFixed fixed6(6), fixed9(9);
      Block block;
      while (blocks.pop(block)) {
        std::size_t id_pos = 0, meta_pos = 0;
        for (std::size_t i = 0; i < block.distance.size(); ++i) {
          const std::size_t row = block.first_row + i;
          if (!heading_input.reader.next()) {
            throw InputError(fmt::format("heading/distance row mismatch: {} ends after {} data rows (line {}), the head "
                                         "CSVs go on to row {}", options.heading_csv.string(), row,
                                         heading_input.reader.line_number(), row + 1));
          }
          for (std::size_t k = 0; k < kIdentityColumns; ++k) {
            const std::string_view id = next_id(block.ids, id_pos);
            if (heading_input.has(k) && !id.empty() && id != heading_input.meta_field(k)) {
              throw InputError(fmt::format("{}: metadata mismatch: {} is '{}' here but '{}' in row {} of the head CSVs",
                                           heading_input.reader.where(heading_input.meta[k]), kMetadataColumns[k],
                                           heading_input.meta_field(k), id, row + 1));
            }
          }
          const double phi = heading_input.reader.number(heading_input.value);
          if (!std::isfinite(phi)) {
            throw InputError(fmt::format("{}: '{}' is not finite", heading_input.reader.where(heading_input.value),
                                         heading_input.reader.field(heading_input.value)));
          }
          double heading = calibration.heading(phi);
          if (!std::isfinite(heading)) {
            throw InputError(fmt::format("{}: heading is not finite", heading_input.reader.where(heading_input.value)));
          }
          if (decoding) {
            // The decoder picks the (heading, distance) label jointly; the released snaps are its fallback.
            const auto decoded = calibration.decoder().protocol.decode(calibration.continuous_heading(phi),
                                                                       block.continuous[i], heading, block.distance[i]);
            heading = decoded.heading;
            const std::string_view meta = next_id(block.distance_meta, meta_pos);
            decoded_distance_out.append(meta.data(), meta.data() + meta.size());
            const std::string_view distance_text = fixed9(decoded.distance);
            append(decoded_distance_out, distance_text);
            decoded_distance_out.append(std::string_view("\r\n"));
            block.distance[i] = reparse(distance_text);
          }
          append_metadata(heading_out, heading_input);
          const std::string heading_text(fixed6(heading));
          append(heading_out, heading_text);
          heading_out.append(std::string_view("\r\n"));
          if (block.self_pair[i] || heading_input.self_pair()) {
            result_out.append(std::string_view("0.000000 0.000000\n"));
            ++report.self_pairs;
          } else {
            // heading_col.csv holds %.6f already, so its text is the result's heading field.
            append(result_out, heading_text);
            result_out.push_back(' ');
            append(result_out, fixed6(block.distance[i]));
            result_out.push_back('\n');
          }
        }
        heading_rows = block.first_row + block.distance.size();
        flush_if_large(heading_out, heading_file);
        if (decoding) flush_if_large(decoded_distance_out, distance_file);
        if (result_out.size() >= (std::size_t{1} << 20) || block.last) {
          result_file.write(result_out.data(), result_out.size());
          if (zip) zip_chunks.push(std::string(result_out.data(), result_out.size()));
          result_out.clear();
        }
        if (block.last && heading_input.reader.next()) {
          throw InputError(fmt::format("heading/distance row mismatch: {}: an extra row beyond the {} data rows of the "
                                       "head CSVs", heading_input.reader.where(), heading_rows));
        }
      }
      heading_file.write(heading_out.data(), heading_out.size());
      if (decoding) distance_file.write(decoded_distance_out.data(), decoded_distance_out.size());
      result_file.write(result_out.data(), result_out.size());
      if (zip && result_out.size()) zip_chunks.push(std::string(result_out.data(), result_out.size()));
    } catch (...) {
      writer_error = std::current_exception();
      failed = true;
      blocks.abort();
      zip_chunks.abort();
    }
    zip_chunks.finish();
  });

  auto stop_pipeline = [&] {
    blocks.abort();
    zip_chunks.abort();
    if (writer.joinable()) writer.join();
    if (zip_thread.joinable()) zip_thread.join();
    zip.reset();  // removes the archive's temporary
  };

  try {
    const Input& base = *inputs[0];
    fmt::memory_buffer distance_out;
    if (!decoding) append_header(distance_out, base, "range_pred");
    Progress progress("rasr-calibrate", options.expected_rows.value_or(0), "rows");
    std::vector<double> candidates(heads);
    std::size_t row = 0;
    CachedFixed fixed9(9);  // released distances are snapped: their texts repeat
    Block block;
    block.first_row = 0;
    for (;;) {
      if (failed) break;
      std::size_t ended = 0;
      for (auto& input : inputs) ended += input->reader.next() ? 0 : 1;
      if (ended == heads) break;
      if (ended != 0) {
        // Name the first file that ended and the first that goes on.
        std::size_t short_file = heads, long_file = heads;
        for (std::size_t h = heads; h-- > 0;) (inputs[h]->reader.row_number() > row ? long_file : short_file) = h;
        throw InputError(fmt::format("head CSV row count mismatch: {} ends after {} data rows, but {} goes on",
                                     options.head_csvs[short_file].string(), row, inputs[long_file]->reader.where()));
      }
      // Aligned rows must name the same pair.
      for (std::size_t h = 1; h < heads; ++h) {
        for (std::size_t k = 0; k < kIdentityColumns; ++k) {
          if (inputs[h]->meta_field(k) != base.meta_field(k)) {
            throw InputError(fmt::format("{}: metadata mismatch: {} is '{}' here but '{}' in {}",
                                         inputs[h]->reader.where(inputs[h]->has(k) ? inputs[h]->meta[k] : 0),
                                         kMetadataColumns[k], inputs[h]->meta_field(k), base.meta_field(k),
                                         base.reader.where(base.has(k) ? base.meta[k] : 0)));
          }
        }
      }
      for (std::size_t h = 0; h < heads; ++h) {
        candidates[h] = inputs[h]->reader.number(inputs[h]->value);
        if (!std::isfinite(candidates[h])) {
          throw InputError(fmt::format("{}: '{}' is not finite", inputs[h]->reader.where(inputs[h]->value),
                                       inputs[h]->reader.field(inputs[h]->value)));
        }
      }
      const Span<double> row_candidates(candidates);
      const double distance = calibration.released_distance(row_candidates);
      if (!std::isfinite(distance)) {
        throw InputError(fmt::format("{}: the candidates give a non-finite distance", base.reader.where()));
      }
      if (decoding) {
        block.distance.push_back(distance);
        block.continuous.push_back(calibration.continuous_distance(row_candidates));
        fmt::memory_buffer meta;
        append_metadata(meta, base);
        block.distance_meta.append(meta.data(), meta.size());
        block.distance_meta.push_back('\0');
      } else {
        append_metadata(distance_out, base);
        const std::string_view distance_text = fixed9(distance);
        append(distance_out, distance_text);
        distance_out.append(std::string_view("\r\n"));
        block.distance.push_back(reparse(distance_text));
      }
      block.self_pair.push_back(base.self_pair() ? 1 : 0);
      for (std::size_t k = 0; k < kIdentityColumns; ++k) {
        const std::string_view id = base.meta_field(k);
        block.ids.append(id.data(), id.size());
        block.ids.push_back('\0');
      }
      ++row;
      if (block.distance.size() == kBlockRows) {
        const std::size_t next_first = row;
        if (!blocks.push(std::move(block))) break;
        block = Block{};
        block.first_row = next_first;
      }
      flush_if_large(distance_out, distance_file);
      if ((row & 0xFFFF) == 0 && options.progress) progress.update(row);
    }
    if (!failed) {
      block.last = true;
      blocks.push(std::move(block));
    }
    blocks.finish();
    writer.join();
    if (zip_thread.joinable()) zip_thread.join();
    if (writer_error) std::rethrow_exception(writer_error);
    if (zip_error) std::rethrow_exception(zip_error);
    if (options.expected_rows && row != *options.expected_rows) {
      throw InputError(fmt::format("row count mismatch: {} has {} rows, expected {}", options.head_csvs[0].string(), row,
                                   *options.expected_rows));
    }
    if (options.expected_self_pairs && report.self_pairs != *options.expected_self_pairs) {
      throw InputError(fmt::format("self-pair count mismatch: {} rows have the same image twice, expected {}",
                                   report.self_pairs, *options.expected_self_pairs));
    }
    distance_file.write(distance_out.data(), distance_out.size());
    report.rows = row;
    // Everything is complete under temporary names; only now do the outputs appear.
    // The archive first: its commit still deflates the last bytes, the likeliest step to fail.
    if (zip) zip->commit();
    distance_file.commit();
    heading_file.commit();
    result_file.commit();
    if (options.progress) {
      progress.update(row);
      progress.finish();
    }
  } catch (...) {
    stop_pipeline();
    if (writer_error) std::rethrow_exception(writer_error);
    throw;
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace rasr::io

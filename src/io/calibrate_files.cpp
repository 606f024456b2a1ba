#include "rasr/io/calibrate_files.hpp"

#include <fmt/compile.h>
#include <fmt/format.h>
#include <zip.h>

#include <array>
#include <chrono>
#include <memory>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/io/atomic_file.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/progress.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
namespace {

// Columns the reference copies from the inputs into distance_col.csv / heading_col.csv.
constexpr std::array<std::string_view, 6> kMetadataColumns = {"manifest_index", "scene_id", "pair_id",
                                                              "json_rel_path",  "image_a",  "image_b"};
// Columns that identify a row; aligned files must agree on them.
constexpr std::size_t kIdentityColumns = 3;
constexpr std::size_t kAbsent = static_cast<std::size_t>(-1);

// The release archive's timestamp, so archives are reproducible.
constexpr int kZipYear = 2026, kZipMonth = 6, kZipDay = 13, kZipHour = 3, kZipMinute = 9, kZipSecond = 54;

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

// Python's csv module (QUOTE_MINIMAL) quotes fields holding a delimiter, quote or line break.
void append_csv_field(fmt::memory_buffer& out, std::string_view field) {
  if (field.find_first_of(",\"\r\n") == std::string_view::npos) {
    out.append(field.data(), field.data() + field.size());
    return;
  }
  out.push_back('"');
  for (char ch : field) {
    if (ch == '"') out.push_back('"');
    out.push_back(ch);
  }
  out.push_back('"');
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
double reparse(const char* begin, const char* end) {
  double value = 0;
  try_parse_double(std::string_view(begin, static_cast<std::size_t>(end - begin)), value);
  return value;
}

void flush_if_large(fmt::memory_buffer& buffer, AtomicFile& file) {
  if (buffer.size() >= (std::size_t{1} << 20)) {
    file.write(buffer.data(), buffer.size());
    buffer.clear();
  }
}

}  // namespace

std::string format_result_line(double heading_deg, double distance_m) {
  char text[64];
  const char* end = fmt::format_to(text, FMT_COMPILE("{:.9f}"), distance_m);
  const double distance = reparse(text, end);
  end = fmt::format_to(text, FMT_COMPILE("{:.6f}"), heading_deg);
  const double heading = reparse(text, end);
  return fmt::format(FMT_COMPILE("{:.6f} {:.6f}"), heading, distance);
}

void write_single_file_zip(const fs::path& zip_path, const fs::path& file, const std::string& entry_name) {
  fs::path temporary = zip_path;
  temporary += ".tmp.zip";
  std::error_code ec;
  fs::remove(temporary, ec);
  int error = 0;
  zip_t* archive = zip_open(temporary.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &error);
  if (!archive) {
    zip_error_t ze;
    zip_error_init_with_code(&ze, error);
    const std::string message = zip_error_strerror(&ze);
    zip_error_fini(&ze);
    throw Error(fmt::format("{}: cannot create zip: {}", temporary.string(), message));
  }
  auto fail = [&](const std::string& what) {
    const std::string message = fmt::format("{}: {}: {}", zip_path.string(), what, zip_strerror(archive));
    zip_discard(archive);
    fs::remove(temporary, ec);
    throw Error(message);
  };
  zip_source_t* source = zip_source_file(archive, file.c_str(), 0, -1);
  if (!source) fail("cannot read " + file.string());
  const zip_int64_t index = zip_file_add(archive, entry_name.c_str(), source, ZIP_FL_OVERWRITE | ZIP_FL_ENC_UTF_8);
  if (index < 0) {
    zip_source_free(source);
    fail("cannot add " + entry_name);
  }
  std::tm when{};
  when.tm_year = kZipYear - 1900;
  when.tm_mon = kZipMonth - 1;
  when.tm_mday = kZipDay;
  when.tm_hour = kZipHour;
  when.tm_min = kZipMinute;
  when.tm_sec = kZipSecond;
  when.tm_isdst = -1;
  zip_file_set_mtime(archive, static_cast<zip_uint64_t>(index), std::mktime(&when), 0);
  zip_set_file_compression(archive, static_cast<zip_uint64_t>(index), ZIP_CM_DEFLATE, 6);
  if (zip_close(archive) != 0) fail("cannot write archive");
  fs::rename(temporary, zip_path, ec);
  if (ec) {
    fs::remove(temporary, ec);
    throw Error(fmt::format("{}: cannot rename from {}", zip_path.string(), temporary.string()));
  }
}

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
  AtomicFile distance_file(report.distance_csv);
  AtomicFile heading_file(report.heading_csv);
  AtomicFile result_file(report.result_txt);

  const Input& base = *inputs[0];
  fmt::memory_buffer distance_out, heading_out, result_out;
  append_header(distance_out, base, "range_pred");
  append_header(heading_out, heading_input, options.heading_column);

  Progress progress("rasr-calibrate", options.expected_rows.value_or(0), "rows");
  std::vector<double> candidates(heads);
  std::size_t row = 0;
  char text[64];
  for (;;) {
    std::size_t ended = 0;
    for (auto& input : inputs) ended += input->reader.next() ? 0 : 1;
    const bool heading_ended = !heading_input.reader.next();
    if (ended == heads && heading_ended) break;
    if (ended != 0) {
      throw InputError(fmt::format("head CSV row count mismatch near row {}: {} of the {} head files end there (first: {})", row,
                                   ended, heads, options.head_csvs[0].string()));
    }
    if (heading_ended) {
      throw InputError(fmt::format("heading/distance row mismatch: {} ends after {} rows, the head CSVs go on",
                                   options.heading_csv.string(), row));
    }
    // Aligned rows must name the same pair.
    for (std::size_t h = 1; h < heads; ++h) {
      for (std::size_t k = 0; k < kIdentityColumns; ++k) {
        if (inputs[h]->meta_field(k) != base.meta_field(k)) {
          throw InputError(fmt::format("metadata mismatch at row {}: {} = '{}' in {} but '{}' in {}", row, kMetadataColumns[k],
                                       base.meta_field(k), options.head_csvs[0].string(), inputs[h]->meta_field(k),
                                       options.head_csvs[h].string()));
        }
      }
    }
    for (std::size_t k = 0; k < kIdentityColumns; ++k) {
      if (base.has(k) && heading_input.has(k) && base.meta_field(k) != heading_input.meta_field(k)) {
        throw InputError(fmt::format("metadata mismatch at row {}: {} = '{}' in the head CSVs but '{}' in {}", row,
                                     kMetadataColumns[k], base.meta_field(k), heading_input.meta_field(k),
                                     options.heading_csv.string()));
      }
    }
    for (std::size_t h = 0; h < heads; ++h) candidates[h] = inputs[h]->reader.number(inputs[h]->value);
    const double phi = heading_input.reader.number(heading_input.value);
    const double distance = calibration.distance(Span<double>(candidates));
    const double heading = calibration.heading(phi);
    if (!std::isfinite(distance)) {
      throw InputError(fmt::format("{}: the candidates give a non-finite distance", base.reader.where()));
    }
    if (!std::isfinite(heading)) {
      throw InputError(fmt::format("{}: heading is not finite", heading_input.reader.where(heading_input.value)));
    }

    append_metadata(distance_out, base);
    const char* distance_end = fmt::format_to(text, FMT_COMPILE("{:.9f}"), distance);
    distance_out.append(text, distance_end);
    distance_out.append(std::string_view("\r\n"));
    const double distance_written = reparse(text, distance_end);

    append_metadata(heading_out, heading_input);
    const char* heading_end = fmt::format_to(text, FMT_COMPILE("{:.6f}"), heading);
    heading_out.append(text, heading_end);
    heading_out.append(std::string_view("\r\n"));
    const double heading_written = reparse(text, heading_end);

    if (base.self_pair() || heading_input.self_pair()) {
      result_out.append(std::string_view("0.000000 0.000000\n"));
      ++report.self_pairs;
    } else {
      fmt::format_to(std::back_inserter(result_out), FMT_COMPILE("{:.6f} {:.6f}\n"), heading_written, distance_written);
    }
    ++row;
    flush_if_large(distance_out, distance_file);
    flush_if_large(heading_out, heading_file);
    flush_if_large(result_out, result_file);
    if ((row & 0xFFFF) == 0 && options.progress) progress.update(row);
  }
  if (options.expected_rows && row != *options.expected_rows) {
    throw InputError(fmt::format("row count mismatch: {} has {} rows, expected {}", options.head_csvs[0].string(), row,
                                 *options.expected_rows));
  }
  distance_file.write(distance_out.data(), distance_out.size());
  heading_file.write(heading_out.data(), heading_out.size());
  result_file.write(result_out.data(), result_out.size());
  report.rows = row;

  // Close everything under temporary names first: a failure anywhere leaves no new output.
  if (options.write_zip) {
    std::fflush(result_file.stream());
    fs::path zip_temporary = report.result_zip;
    zip_temporary += ".tmp.pending";
    write_single_file_zip(zip_temporary, result_file.temporary(), "result.txt");
    std::error_code ec;
    try {
      distance_file.commit();
      heading_file.commit();
      result_file.commit();
    } catch (...) {
      fs::remove(zip_temporary, ec);
      throw;
    }
    fs::rename(zip_temporary, report.result_zip, ec);
    if (ec) throw Error(fmt::format("{}: cannot rename from {}", report.result_zip.string(), zip_temporary.string()));
  } else {
    distance_file.commit();
    heading_file.commit();
    result_file.commit();
  }
  if (options.progress) {
    progress.update(row);
    progress.finish();
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace rasr::io

#include "rasr/batch/merge.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/io/shard_identity.hpp"

namespace rasr::batch {
using namespace rasr::io;  // moved from io: the engine reads and writes through io throughout
namespace fs = std::filesystem;

namespace {

// Reads a CSV file record by record as raw bytes (line end included), so rows can be copied
// verbatim; a quoted field may span lines.
class RecordReader {
 public:
  explicit RecordReader(fs::path path) : path_(std::move(path)), buffer_(std::size_t{1} << 22) {
    file_ = formats::open_input_file(path_);
  }
  ~RecordReader() {
    if (file_) std::fclose(file_);
  }
  RecordReader(const RecordReader&) = delete;
  RecordReader& operator=(const RecordReader&) = delete;

  // The next record into `record`; false at the end of the file. A last record without a line
  // end sets torn().
  bool next() {
    record_.clear();
    line_ = next_line_;
    std::size_t quotes = 0;
    while (true) {
      if (pos_ == len_ && !fill()) {
        if (record_.empty()) return false;
        torn_ = true;
        return true;
      }
      const char* begin = buffer_.data() + pos_;
      const char* end = buffer_.data() + len_;
      const char* nl = static_cast<const char*>(std::memchr(begin, '\n', static_cast<std::size_t>(end - begin)));
      const char* stop = nl ? nl + 1 : end;
      quotes += static_cast<std::size_t>(std::count(begin, stop, '"'));
      record_.append(begin, stop);
      if (record_.size() > formats::kMaxCsvRecordBytes) {
        throw InputError(fmt::format("{}, line {}: a record of more than {} bytes without a line end", path_.string(),
                                     line_, formats::kMaxCsvRecordBytes));
      }
      pos_ = static_cast<std::size_t>(stop - buffer_.data());
      if (nl) {
        ++next_line_;
        if (quotes % 2 == 0) return true;  // the line end is not inside a quoted field
      }
    }
  }

  const std::string& record() const noexcept { return record_; }
  std::size_t line() const noexcept { return line_; }  // 1-based line where the record starts
  bool torn() const noexcept { return torn_; }
  const fs::path& path() const noexcept { return path_; }
  std::uint64_t bytes_read() const noexcept { return bytes_; }

 private:
  bool fill() {
    len_ = std::fread(buffer_.data(), 1, buffer_.size(), file_);
    pos_ = 0;
    if (len_ == 0 && std::ferror(file_)) {
      throw IoError(path_, errno, "read failed");
    }
    bytes_ += len_;
    return len_ > 0;
  }

  fs::path path_;
  std::FILE* file_ = nullptr;
  std::vector<char> buffer_;
  std::size_t pos_ = 0, len_ = 0;
  std::string record_;
  std::size_t line_ = 0, next_line_ = 1;
  std::uint64_t bytes_ = 0;
  bool torn_ = false;
};

// The fields of one record (line end dropped), quoted fields still quoted.
void split_fields(std::string_view record, std::vector<std::string_view>& fields) {
  fields.clear();
  while (!record.empty() && (record.back() == '\n' || record.back() == '\r')) record.remove_suffix(1);
  std::size_t start = 0;
  bool quoted = false;
  for (std::size_t i = 0; i < record.size(); ++i) {
    const char c = record[i];
    if (c == '"') quoted = !quoted;
    else if (c == ',' && !quoted) {
      fields.push_back(record.substr(start, i - start));
      start = i + 1;
    }
  }
  fields.push_back(record.substr(start));
}

std::string unquote(std::string_view field) {
  if (field.size() < 2 || field.front() != '"') return std::string(field);
  std::string out;
  for (std::size_t i = 1; i + 1 < field.size(); ++i) {
    out += field[i];
    if (field[i] == '"' && field[i + 1] == '"') ++i;
  }
  return out;
}

struct Shard {
  fs::path path;
  std::string header;  // raw header record
  std::vector<std::string> columns;
  std::size_t index_column = 0;
  std::optional<std::size_t> valid_column;
  std::optional<std::size_t> first;  // first manifest_index; none for a shard without rows
  std::size_t rows = 0;              // filled while merging
  std::optional<ShardIdentity> identity;
};

std::string where(const RecordReader& r, std::size_t row) {
  return fmt::format("{}, row {} (line {})", r.path().string(), row, r.line());
}

std::size_t manifest_index_of(const RecordReader& r, const std::vector<std::string_view>& fields, const Shard& s,
                              std::size_t row) {
  if (r.torn()) {
    throw InputError(fmt::format("{}: torn last line (no line end): the shard was cut off while being written; "
                                 "rerun its extraction (it resumes) before merging",
                                 where(r, row)));
  }
  if (fields.size() != s.columns.size()) {
    throw InputError(fmt::format("{}: {} fields where the header has {}", where(r, row), fields.size(),
                                 s.columns.size()));
  }
  const std::string_view text = fields[s.index_column];
  std::size_t value = 0;
  bool ok = !text.empty() && text.size() <= 18;
  for (char c : text) {
    if (c < '0' || c > '9') ok = false;
    else value = value * 10 + static_cast<std::size_t>(c - '0');
  }
  if (!ok) {
    throw InputError(fmt::format("{}: manifest_index \"{}\" is not a non-negative whole number", where(r, row), text));
  }
  return value;
}

Shard open_shard(const fs::path& path) {
  if (path.extension() == ".partial") {
    throw InputError(path.string() + ": an unfinished shard (.partial): rerun its extraction, which resumes it, "
                                     "and merge the finished file");
  }
  Shard s;
  s.path = path;
  s.identity = read_shard_identity(path);
  RecordReader r(path);
  if (!r.next()) throw InputError(path.string() + ": empty file (no header line)");
  if (r.torn()) throw InputError(path.string() + ": torn header (no line end): the shard was cut off while being written");
  s.header = r.record();
  std::vector<std::string_view> fields;
  split_fields(s.header, fields);
  for (auto f : fields) s.columns.push_back(unquote(f));
  const auto it = std::find(s.columns.begin(), s.columns.end(), "manifest_index");
  if (it == s.columns.end()) throw InputError(path.string() + ": no manifest_index column in the header");
  s.index_column = static_cast<std::size_t>(it - s.columns.begin());
  const auto valid = std::find(s.columns.begin(), s.columns.end(), "is_valid");
  if (valid != s.columns.end()) s.valid_column = static_cast<std::size_t>(valid - s.columns.begin());
  if (r.next()) {
    split_fields(r.record(), fields);
    s.first = manifest_index_of(r, fields, s, 1);
  }
  return s;
}

void check_same_header(const Shard& reference, const Shard& s) {
  if (s.header == reference.header) return;
  const std::size_t n = std::min(reference.columns.size(), s.columns.size());
  for (std::size_t c = 0; c < n; ++c) {
    if (reference.columns[c] != s.columns[c]) {
      throw InputError(fmt::format("{}: header differs from {} at column {}: \"{}\" where that has \"{}\"",
                                   s.path.string(), reference.path.string(), c + 1, s.columns[c], reference.columns[c]));
    }
  }
  if (reference.columns.size() != s.columns.size()) {
    throw InputError(fmt::format("{}: header has {} columns, {} has {}", s.path.string(), s.columns.size(),
                                 reference.path.string(), reference.columns.size()));
  }
  throw InputError(fmt::format("{}: header line differs from {} (line ends or quoting)", s.path.string(),
                               reference.path.string()));
}


std::string identity_text(const Shard& s) {
  const ShardIdentity& i = *s.identity;
  return fmt::format("shard {} of {} of a split of {} pairs (pair list {})", i.shard_id, i.num_shards, i.total_pairs,
                     i.pair_list_sha256.substr(0, 12));
}

// The set is one split's shards 0..K-1, each once; returns the split's pair count. Without
// identities (shards not written by a sharded extraction) only `expected_rows` can tell.
std::optional<std::size_t> check_shard_set(const std::vector<Shard>& shards, std::optional<std::size_t> expected_rows) {
  const Shard* with = nullptr;
  const Shard* without = nullptr;
  for (const Shard& s : shards) (s.identity ? with : without) = &s;
  if (!with) {
    if (expected_rows) return expected_rows;
    throw InputError(fmt::format(
        "{}: no shard identity ({}): rasr-extract and rasr-pairuav --num-shards write one beside every shard; "
        "without it a missing shard cannot be told from a complete set, so pass --expected-rows N (the split's "
        "pair count) to merge these anyway",
        without->path.string(), shard_identity_path(without->path).string()));
  }
  if (without) {
    throw InputError(fmt::format("{}: no shard identity ({}), while {} is {}: a foreign shard?", without->path.string(),
                                 shard_identity_path(without->path).filename().string(), with->path.string(),
                                 identity_text(*with)));
  }
  const ShardIdentity& ref = *with->identity;
  // By shard id, sized by the shards given, never by the count a file claims.
  std::map<long long, const Shard*> by_id;
  for (const Shard& s : shards) {
    const ShardIdentity& i = *s.identity;
    if (i.num_shards != ref.num_shards || i.total_pairs != ref.total_pairs || i.pair_list_sha256 != ref.pair_list_sha256) {
      throw InputError(fmt::format("{}: a foreign shard: it is {}, {} is {}", s.path.string(), identity_text(s),
                                   with->path.string(), identity_text(*with)));
    }
    const auto [slot, fresh] = by_id.emplace(i.shard_id, &s);
    if (!fresh) {
      throw InputError(fmt::format("{}: shard {} of {} given twice (also {})", s.path.string(), i.shard_id, i.num_shards,
                                   slot->second->path.string()));
    }
  }
  const std::size_t count = static_cast<std::size_t>(ref.num_shards) - by_id.size();
  if (count > 0) {
    std::vector<std::string> missing;
    for (long long k = 0; k < ref.num_shards && missing.size() < formats::kMaxListedErrors; ++k) {
      if (!by_id.count(k)) missing.push_back(std::to_string(k));
    }
    throw InputError(fmt::format("{} of the {} shards missing: shard{} {} (of the split of {} pairs that {} belongs to)",
                                 count, ref.num_shards, count == 1 ? "" : "s", formats::capped_list(missing, count),
                                 ref.total_pairs, with->path.string()));
  }
  if (expected_rows && *expected_rows != ref.total_pairs) {
    throw InputError(fmt::format("rasr-merge: the shards are of a split of {} pairs, --expected-rows says {}",
                                 ref.total_pairs, *expected_rows));
  }
  return ref.total_pairs;
}

}  // namespace

MergeReport merge_shards(const std::vector<fs::path>& paths, const fs::path& out, const MergeOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (paths.empty()) throw InvalidArgument("rasr-merge: no shards given");
  std::vector<Shard> shards;
  std::uint64_t total_bytes = 0;
  for (const auto& p : paths) {
    std::error_code ec;
    if (fs::equivalent(p, out, ec)) throw InvalidArgument(p.string() + ": a shard cannot also be the output");
    shards.push_back(open_shard(p));
    check_same_header(shards.front(), shards.back());
    total_bytes += fs::file_size(p, ec);
  }
  const std::optional<std::size_t> expected_rows = check_shard_set(shards, options.expected_rows);
  // By content: the first manifest_index (shards without rows last, they add nothing).
  std::stable_sort(shards.begin(), shards.end(), [](const Shard& a, const Shard& b) {
    if (!a.first || !b.first) return a.first.has_value() && !b.first.has_value();
    return *a.first < *b.first;
  });

  MergeReport report;
  report.shards = shards.size();
  CsvFile file(out);
  file.write(shards.front().header);
  Progress progress("rasr-merge", total_bytes, "bytes", options.log);
  std::uint64_t done_bytes = 0;
  std::size_t expected = 0;
  std::vector<std::string_view> fields;
  for (std::size_t k = 0; k < shards.size(); ++k) {
    Shard& s = shards[k];
    report.order.push_back(s.path);
    RecordReader r(s.path);
    r.next();  // the header, checked above
    std::size_t row = 0;
    while (r.next()) {
      ++row;
      split_fields(r.record(), fields);
      const std::size_t index = manifest_index_of(r, fields, s, row);
      if (index != expected) {
        if (index > expected) {
          throw InputError(fmt::format(
              "{}: manifest_index {} where {} was expected: {} missing (no shard before it holds them) or the rows "
              "are out of order",
              where(r, row), index, expected,
              index == expected + 1 ? fmt::format("row {} is", expected)
                                    : fmt::format("rows {}..{} are", expected, index - 1)));
        }
        // A duplicate: find where the index was first seen (earlier shards hold contiguous runs).
        std::string first_seen = "earlier in this shard";
        for (std::size_t j = 0; j < k; ++j) {
          if (shards[j].first && index >= *shards[j].first && index < *shards[j].first + shards[j].rows) {
            first_seen = fmt::format("also in {}, row {}", shards[j].path.string(), index - *shards[j].first + 1);
          }
        }
        throw InputError(
            fmt::format("{}: manifest_index {} appears twice ({}): shards overlap", where(r, row), index, first_seen));
      }
      ++expected;
      if (s.valid_column && !is_valid_flag(fields[*s.valid_column])) ++report.invalid_rows;
      file.write(r.record());
      progress.update(done_bytes + r.bytes_read());
    }
    s.rows = row;
    if (s.identity && row != s.identity->shard_rows) {
      throw InputError(fmt::format("{}: {} rows where its identity ({}) says {}: an extraction cut short (--limit?)",
                                   s.path.string(), row, shard_identity_path(s.path).filename().string(),
                                   s.identity->shard_rows));
    }
    done_bytes += r.bytes_read();
  }
  if (expected_rows && expected != *expected_rows) {
    throw InputError(fmt::format("rasr-merge: the shards hold manifest_index 0..{} ({} rows), expected {} rows: {}",
                                 expected == 0 ? std::string("(none)") : std::to_string(expected - 1), expected,
                                 *expected_rows,
                                 expected < *expected_rows ? "shards are missing at the end" : "too many rows"));
  }
  file.commit();
  if (options.progress) progress.finish();
  report.rows = expected;
  if (shards.front().identity) {
    report.num_shards = static_cast<std::size_t>(shards.front().identity->num_shards);
    report.pair_list_sha256 = shards.front().identity->pair_list_sha256;
  }
  std::error_code ec;
  report.bytes = fs::file_size(out, ec);
  report.seconds = seconds_since(start);
  return report;
}

}  // namespace rasr::batch

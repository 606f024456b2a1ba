#include "rasr/io/csv.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/limits.hpp"

namespace rasr::io {
namespace {

std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

constexpr std::size_t kChunk = std::size_t{1} << 22;  // 4 MiB reads keep syscalls rare
// The first read: enough for a header, without reading (and allocating) 4 MiB of a file whose
// header is all that is wanted (FeatureTableReader checks every file's header up front).
constexpr std::size_t kFirstChunk = std::size_t{1} << 16;

}  // namespace

bool try_parse_double(std::string_view text, double& out) noexcept {
  text = trim(text);
  if (!text.empty() && text.front() == '+') {
    text.remove_prefix(1);
    if (!text.empty() && (text.front() == '-' || text.front() == '+')) return false;
  }
  if (text.empty()) return false;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, out);
  if (ptr != end) return false;
  // from_chars reports out-of-range values instead of returning +-inf/0 as Python does.
  if (ec == std::errc::result_out_of_range) {
    out = std::strtod(std::string(text).c_str(), nullptr);
    return true;
  }
  return ec == std::errc();
}

std::string csv_field(std::string_view text) {
  if (text.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(text);
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

double parse_double(std::string_view text, std::string_view context) {
  double value = 0.0;
  if (!try_parse_double(text, value)) {
    throw InputError(fmt::format("{}: '{}' is not a number", context, text));
  }
  return value;
}

long long parse_int(std::string_view text, std::string_view context) {
  std::string_view t = trim(text);
  if (!t.empty() && t.front() == '+') t.remove_prefix(1);
  long long value = 0;
  const char* end = t.data() + t.size();
  auto [ptr, ec] = std::from_chars(t.data(), end, value);
  if (t.empty() || ptr != end || ec != std::errc()) {
    throw InputError(fmt::format("{}: '{}' is not a whole number", context, text));
  }
  return value;
}

struct CsvReader::State {
  std::filesystem::path path;
  std::FILE* file = nullptr;
  std::vector<std::string> header;
  // Unread bytes are [begin, end) of buffer: allocated without zero-filling (a vector's resize
  // zeroed every byte before fread overwrote it) and grown only for a record longer than what
  // is free.
  std::unique_ptr<char[]> buffer;
  std::size_t capacity = 0;
  std::size_t begin = 0, end = 0;
  bool eof = false;
  std::vector<std::string_view> fields;
  std::string_view row_text;    // the bytes every field of the current record views into
  std::string unquoted;         // storage for fields that needed unquoting
  std::vector<std::pair<std::size_t, std::size_t>> unquoted_spans;
  std::size_t row = 0, line = 0;  // the current record's data row and its first file line
  std::size_t lines_done = 0;       // file lines consumed so far (a quoted field may span lines)
  std::uint64_t consumed = 0, size = 0, fetched = 0;

  // "FILE, row N (line L)" for the record being read: the header is row 0, data rows count from 1.
  std::string where_reading(std::size_t field) const {
    const std::string place = row == 0 && header.empty()
                                  ? fmt::format("{}, header (line {})", path.string(), line)
                                  : fmt::format("{}, row {} (line {})", path.string(), row + 1, line);
    if (field < header.size()) return fmt::format("{}, column '{}'", place, header[field]);
    return fmt::format("{}, column {}", place, field + 1);
  }
  [[noreturn]] void malformed(std::size_t field, const std::string& what) const {
    throw InputError(fmt::format("{}: {}", where_reading(field), what));
  }
  // The one rule of every table reader: a last record without a line end was cut off mid-write
  // (possibly mid-number), so it is refused rather than read as a shorter value.
  [[noreturn]] void torn() const {
    throw InputError(fmt::format("{}: torn last line (no line end): the file was cut off while being written",
                                 row == 0 && header.empty() ? fmt::format("{}, header (line {})", path.string(), line)
                                                            : fmt::format("{}, row {} (line {})", path.string(), row + 1, line)));
  }
  void check_record_length(std::size_t bytes) const {
    if (bytes > formats::kMaxCsvRecordBytes) {
      throw InputError(fmt::format("{}, line {}: a record of more than {} bytes without a line end", path.string(),
                                   lines_done + 1, formats::kMaxCsvRecordBytes));
    }
  }
  static bool blank(std::string_view text) noexcept {
    return text.find_first_not_of(" \t\r") == std::string_view::npos;
  }
  void start_record(std::string_view text) {
    line = lines_done + 1;
    lines_done += 1 + static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
  }

  ~State() {
    if (file) std::fclose(file);
  }

  void grow(std::size_t wanted) {
    std::unique_ptr<char[]> bigger(new char[wanted]);
    if (end > begin) std::memcpy(bigger.get(), buffer.get() + begin, end - begin);
    buffer = std::move(bigger);
    capacity = wanted;
    end -= begin;
    begin = 0;
  }

  // Moves the unread bytes to the front and reads more behind them; false at the end of the file.
  bool fill() {
    if (eof) return false;
    if (begin > 0) {
      std::memmove(buffer.get(), buffer.get() + begin, end - begin);
      end -= begin;
      begin = 0;
    }
    // Small files get a small buffer: a 4 MiB one per reader costs more than the file.
    const std::uint64_t left = size > fetched ? size - fetched : 0;
    const std::size_t most = fetched == 0 ? kFirstChunk : kChunk;
    const std::size_t chunk = size == 0 ? most : static_cast<std::size_t>(std::clamp<std::uint64_t>(left + 1, 4096, most));
    if (capacity - end < chunk / 2 + 1) grow(std::max(2 * capacity, end + chunk));
    const std::size_t got = std::fread(buffer.get() + end, 1, capacity - end, file);
    fetched += got;
    if (got == 0) {
      if (std::ferror(file)) throw InputError(fmt::format("{}: read error", path.string()));
      eof = true;
      return false;
    }
    end += got;
    return true;
  }

  // Splits [p, stop) at commas into `fields`, the current field starting at `field_start`;
  // returns where it stopped: the first '\n' or '"', or `stop`. Sixteen bytes per step: rows of
  // hundreds of numbers are mostly bytes that are none of the three.
  const char* split_unquoted(const char* p, const char* const stop, const char*& field_start) {
#if defined(__SSE2__)
    const __m128i comma = _mm_set1_epi8(','), newline = _mm_set1_epi8('\n'), quote = _mm_set1_epi8('"');
    for (; stop - p >= 16; p += 16) {
      const __m128i bytes = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
      const __m128i hits = _mm_or_si128(_mm_or_si128(_mm_cmpeq_epi8(bytes, comma), _mm_cmpeq_epi8(bytes, newline)),
                                        _mm_cmpeq_epi8(bytes, quote));
      for (unsigned mask = static_cast<unsigned>(_mm_movemask_epi8(hits)); mask != 0; mask &= mask - 1) {
        const char* const at = p + __builtin_ctz(mask);
        if (*at != ',') return at;
        fields.emplace_back(field_start, static_cast<std::size_t>(at - field_start));
        field_start = at + 1;
      }
    }
#endif
    for (; p != stop; ++p) {
      const char ch = *p;
      if (ch == ',') {
        fields.emplace_back(field_start, static_cast<std::size_t>(p - field_start));
        field_start = p + 1;
      } else if (ch == '\n' || ch == '"') {
        return p;
      }
    }
    return stop;
  }

  // Reads the next physical record into `fields`; false at end of file.
  bool read_record() {
    // Fast path: one pass over an unquoted line splits it at commas and finds its end.
    for (;;) {
      const char* const line_start = buffer.get() + begin;
      const char* const stop = buffer.get() + end;
      const char* field_start = line_start;
      fields.clear();
      const char* const p = split_unquoted(line_start, stop, field_start);
      if (p != stop && *p == '"') break;
      if (p == stop && !eof) {
        check_record_length(static_cast<std::size_t>(stop - line_start));
        fill();  // the line goes on in the next chunk (or the file ends): rescan with fresh pointers
        continue;
      }
      if (p == stop && begin == end) return false;
      if (p == stop) {
        const std::string_view rest(line_start, static_cast<std::size_t>(stop - line_start));
        if (blank(rest)) {
          consumed += rest.size();
          begin = end;
          return false;
        }
        line = lines_done + 1;
        torn();
      }
      const char* line_end = p;
      if (line_end != line_start && line_end[-1] == '\r') --line_end;
      line_end = std::max(line_end, field_start);
      fields.emplace_back(field_start, static_cast<std::size_t>(line_end - field_start));
      row_text = std::string_view(line_start, static_cast<std::size_t>(line_end - line_start));
      line = ++lines_done;
      const std::size_t length = static_cast<std::size_t>(p - line_start) + (p == stop ? 0 : 1);
      consumed += length;
      begin += length;
      return true;
    }
    return read_quoted_record();
  }

  // A record with quotes: find its end (a newline outside quotes), then unquote its fields.
  bool read_quoted_record() {
    std::size_t scan = begin;
    for (;;) {
      const char* base = buffer.get();
      const void* nl = scan < end ? std::memchr(base + scan, '\n', end - scan) : nullptr;
      if (nl) {
        const std::size_t pos = static_cast<const char*>(nl) - base;
        const std::string_view candidate(base + begin, pos - begin);
        if (std::count(candidate.begin(), candidate.end(), '"') % 2 == 0) {
          start_record(candidate);
          consumed += pos + 1 - begin;
          split(candidate);
          begin = pos + 1;
          return true;
        }
        scan = pos + 1;  // the newline is inside a quoted field
        continue;
      }
      const std::size_t offset = scan - begin;
      check_record_length(end - begin);
      if (!fill()) {
        if (begin == end) return false;
        const std::string_view last(buffer.get() + begin, end - begin);
        start_record(last);
        if (std::count(last.begin(), last.end(), '"') % 2 != 0) {
          // Name the field whose quote opens and never closes.
          std::size_t field = 0;
          bool in_quotes = false;
          for (char ch : last) {
            if (ch == '"') in_quotes = !in_quotes;
            else if (ch == ',' && !in_quotes) ++field;
          }
          malformed(field, "unterminated quote (the quoted field runs to the end of the file)");
        }
        torn();
      }
      scan = begin + offset;
    }
  }

  void split(std::string_view record) {
    if (!record.empty() && record.back() == '\r') record.remove_suffix(1);
    fields.clear();
    if (std::memchr(record.data(), '"', record.size()) == nullptr) {
      // One pass over the bytes beats a search call per (short) field.
      const char* p = record.data();
      const char* const stop = p + record.size();
      const char* field_start = p;
      for (; p != stop; ++p) {
        if (*p == ',') {
          fields.emplace_back(field_start, static_cast<std::size_t>(p - field_start));
          field_start = p + 1;
        }
      }
      fields.emplace_back(field_start, static_cast<std::size_t>(stop - field_start));
      row_text = record;
      return;
    }
    // Quoted fields: unquote into `unquoted`, then point views at it.
    unquoted.clear();
    unquoted_spans.clear();
    std::size_t i = 0;
    for (;;) {
      const std::size_t start = unquoted.size();
      const std::size_t field = unquoted_spans.size();
      if (i < record.size() && record[i] == '"') {
        ++i;
        bool closed = false;
        for (; i < record.size(); ++i) {
          if (record[i] == '"') {
            if (i + 1 < record.size() && record[i + 1] == '"') {
              unquoted.push_back('"');
              ++i;
            } else {
              ++i;
              closed = true;
              break;
            }
          } else {
            unquoted.push_back(record[i]);
          }
        }
        if (!closed) malformed(field, "unterminated quote");
        while (i < record.size() && (record[i] == ' ' || record[i] == '\t')) ++i;
        if (i < record.size() && record[i] != ',')
          malformed(field, fmt::format("text after the closing quote (byte {} of the record)", i + 1));
      } else {
        for (; i < record.size() && record[i] != ','; ++i) {
          if (record[i] == '"')
            malformed(field, fmt::format("a quote inside an unquoted field (byte {} of the record); "
                                         "quote the whole field and double the quote", i + 1));
          unquoted.push_back(record[i]);
        }
      }
      unquoted_spans.emplace_back(start, unquoted.size() - start);
      if (i >= record.size()) break;
      ++i;  // the comma
      if (i == record.size()) {
        unquoted_spans.emplace_back(unquoted.size(), 0);
        break;
      }
    }
    for (const auto& [offset, length] : unquoted_spans) {
      fields.emplace_back(unquoted.data() + offset, length);
    }
    row_text = unquoted;
  }
};

CsvReader::CsvReader(const std::filesystem::path& path) : state_(std::make_unique<State>()) {
  state_->path = path;
  state_->file = formats::open_input_file(path, ErrorKind::invalid_input, &state_->size);
  if (!state_->read_record()) throw InputError(fmt::format("{}: empty file, expected a CSV header", path.string()));
  std::vector<std::string> names;
  for (auto f : state_->fields) names.emplace_back(trim(f));
  // A UTF-8 byte-order mark is not part of the first column's name.
  if (!names.empty() && names[0].rfind("\xEF\xBB\xBF", 0) == 0) names[0].erase(0, 3);
  if (names.size() == 1 && names[0].empty()) {
    throw InputError(fmt::format("{}, header (line {}): blank header line", path.string(), state_->line));
  }
  // A repeated name would make column lookups silently pick the first copy.
  for (std::size_t i = 0; i < names.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (names[i] == names[j]) {
        throw InputError(fmt::format("{}, header (line {}), column {}: duplicate column name '{}' (also column {})",
                                     path.string(), state_->line, i + 1, names[i], j + 1));
      }
    }
  }
  state_->header = std::move(names);
  state_->fields.clear();
  state_->row_text = {};
}

CsvReader::~CsvReader() = default;
CsvReader::CsvReader(CsvReader&&) noexcept = default;
CsvReader& CsvReader::operator=(CsvReader&&) noexcept = default;

const std::filesystem::path& CsvReader::path() const noexcept { return state_->path; }
const std::vector<std::string>& CsvReader::header() const noexcept { return state_->header; }

std::optional<std::size_t> CsvReader::column(std::string_view name) const noexcept {
  const auto& h = state_->header;
  const auto it = std::find(h.begin(), h.end(), name);
  if (it == h.end()) return std::nullopt;
  return static_cast<std::size_t>(it - h.begin());
}

std::size_t CsvReader::require_column(std::string_view name) const {
  if (auto c = column(name)) return *c;
  throw InputError(fmt::format("{}: missing column '{}' (header has {} columns)", state_->path.string(), name,
                               state_->header.size()));
}

bool CsvReader::next() {
  for (;;) {
    if (!state_->read_record()) {
      state_->fields.clear();
      state_->row_text = {};
      return false;
    }
    if (state_->fields.size() == 1 && trim(state_->fields[0]).empty()) continue;  // blank line
    if (state_->fields.size() != state_->header.size()) {
      const std::size_t n = state_->fields.size();
      throw InputError(fmt::format("{}: has {} fields, the header has {} ({})", state_->where_reading(std::min(n, state_->header.size())), n,
                                   state_->header.size(), n > state_->header.size() ? "an extra field" : "a field is missing"));
    }
    ++state_->row;
    return true;
  }
}

std::size_t CsvReader::fields() const noexcept { return state_->fields.size(); }
std::string_view CsvReader::row_text() const noexcept { return state_->row_text; }

std::string_view CsvReader::field(std::size_t i) const {
  if (i >= state_->fields.size()) {
    throw InputError(fmt::format("{}: has {} fields, expected at least {}", where(i), state_->fields.size(), i + 1));
  }
  return state_->fields[i];
}

double CsvReader::number(std::size_t i) const {
  const std::string_view text = field(i);
  double value = 0.0;
  if (!try_parse_double(text, value)) throw InputError(fmt::format("{}: '{}' is not a number", where(i), text));
  return value;
}

std::size_t CsvReader::row_number() const noexcept { return state_->row; }
std::size_t CsvReader::line_number() const noexcept { return state_->line; }

std::string CsvReader::where() const {
  return fmt::format("{}, row {} (line {})", state_->path.string(), state_->row, state_->line);
}

std::string CsvReader::where(std::size_t column_index) const {
  const auto& h = state_->header;
  if (column_index < h.size()) return fmt::format("{}, column '{}'", where(), h[column_index]);
  return fmt::format("{}, column {}", where(), column_index + 1);
}

std::uint64_t CsvReader::bytes_read() const noexcept { return state_->consumed; }
std::uint64_t CsvReader::file_size() const noexcept { return state_->size; }

}  // namespace rasr::io

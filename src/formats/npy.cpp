#include "rasr/formats/npy.hpp"

#include <algorithm>
#include <charconv>
#include <cctype>
#include <cstring>
#include <fstream>
#include <iterator>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/atomic_file.hpp"

namespace rasr::formats {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr std::size_t kMagicSize = 6;

// The element types a .npy can hold, for messages.
std::string supported_types() {
  std::string names;
  for (const auto& d : detail::kDTypes) {
    if (!d.npy) continue;
    if (!names.empty()) names += ", ";
    names += d.name;
  }
  return names;
}

// Minimal reader for the header's Python dict literal: {'descr': '<f4', 'fortran_order': False,
// 'shape': (2, 3), }.
struct HeaderParser {
  const std::string& text;
  const std::string& name;
  std::size_t pos = 0;

  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(name + ": malformed .npy header (" + what + "): " + text);
  }
  void skip() {
    while (pos < text.size() && std::isspace(static_cast<unsigned char>(text[pos]))) ++pos;
  }
  bool accept(char c) {
    skip();
    if (pos < text.size() && text[pos] == c) { ++pos; return true; }
    return false;
  }
  void expect(char c) {
    if (!accept(c)) fail(std::string("expected '") + c + "'");
  }
  std::string string_literal() {
    skip();
    if (pos >= text.size() || (text[pos] != '\'' && text[pos] != '"')) fail("expected a string");
    char quote = text[pos++];
    std::size_t end = text.find(quote, pos);
    if (end == std::string::npos) fail("unterminated string");
    std::string out = text.substr(pos, end - pos);
    pos = end + 1;
    return out;
  }
  std::string word() {
    skip();
    std::size_t start = pos;
    while (pos < text.size() && std::isalnum(static_cast<unsigned char>(text[pos]))) ++pos;
    return text.substr(start, pos - start);
  }
  std::vector<std::int64_t> shape() {
    expect('(');
    std::vector<std::int64_t> dims;
    while (!accept(')')) {
      std::string digits = word();
      if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit))
        fail("bad shape entry");
      std::int64_t d = 0;
      const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), d);
      if (ec != std::errc() || end != digits.data() + digits.size())
        fail("dimension " + digits + " does not fit in 64 bits");
      dims.push_back(d);
      if (!accept(',')) { expect(')'); break; }
    }
    return dims;
  }
};

struct Header {
  DType type;
  bool big_endian = false;
  bool fortran_order = false;
  std::vector<std::int64_t> shape;
};

Header parse_header(const std::string& text, const std::string& name) {
  HeaderParser p{text, name};
  Header header{};
  bool have_descr = false, have_order = false, have_shape = false;
  p.expect('{');
  while (!p.accept('}')) {
    std::string key = p.string_literal();
    p.expect(':');
    if (key == "descr") {
      std::string descr = p.string_literal();
      if (descr.size() < 2) p.fail("bad descr '" + descr + "'");
      char order = descr[0];
      std::string kind = descr.substr(1);
      header.big_endian = order == '>';
      bool known = false;
      for (const auto& d : detail::kDTypes) {
        if (d.npy && kind == d.npy + 1) {
          header.type = d.dtype;
          known = true;
        }
      }
      if (!known)
        throw FormatError(name + ": unsupported .npy element type '" + descr + "' (supported: " +
                          supported_types() + ")");
      have_descr = true;
    } else if (key == "fortran_order") {
      std::string value = p.word();
      if (value != "True" && value != "False") p.fail("bad fortran_order");
      header.fortran_order = value == "True";
      have_order = true;
    } else if (key == "shape") {
      header.shape = p.shape();
      have_shape = true;
    } else {
      p.fail("unknown key '" + key + "'");
    }
    if (!p.accept(',')) { p.expect('}'); break; }
  }
  if (!have_descr || !have_order || !have_shape) p.fail("missing descr, fortran_order or shape");
  for (std::int64_t d : header.shape)
    if (d < 0) p.fail("negative dimension");
  return header;
}

// Reorders Fortran-order elements into C order.
std::vector<std::byte> fortran_to_c(const std::vector<std::byte>& in,
                                    const std::vector<std::int64_t>& shape, std::size_t item) {
  std::vector<std::byte> out(in.size());
  const std::size_t n = in.size() / item, nd = shape.size();
  std::vector<std::int64_t> index(nd, 0);
  std::vector<std::size_t> fstride(nd, 1);
  for (std::size_t a = 1; a < nd; ++a) fstride[a] = fstride[a - 1] * shape[a - 1];
  for (std::size_t c = 0; c < n; ++c) {
    std::size_t f = 0;
    for (std::size_t a = 0; a < nd; ++a) f += index[a] * fstride[a];
    std::memcpy(out.data() + c * item, in.data() + f * item, item);
    for (std::size_t a = nd; a-- > 0;) {
      if (++index[a] < shape[a]) break;
      index[a] = 0;
    }
  }
  return out;
}

[[noreturn]] void wrong_type(const std::filesystem::path& path, DType stored, const char* want) {
  throw FormatError(path.string() + ": .npy holds " + dtype_name(stored) + ", expected " +
                    want);
}

std::string serialise(DType type, const std::vector<std::size_t>& shape, const void* data) {
  std::size_t count = 1;
  for (const std::size_t d : shape) count *= d;  // the shape of an array in memory: it fits
  const char* descr = npy_descr(type);
  if (!descr) throw InvalidArgument(std::string(".npy has no element type ") + dtype_name(type));
  std::string dict = std::string("{'descr': '") + descr +
                     "', 'fortran_order': False, 'shape': " + format_shape(shape) + ", }";
  // Pad so that magic + version + length + dict + '\n' is a multiple of 64 bytes.
  std::size_t prefix = kMagicSize + 2 + 2;
  bool v2 = false;
  std::size_t total = prefix + dict.size() + 1;
  std::size_t padded = (total + 63) / 64 * 64;
  if (padded - prefix > 65535) {
    v2 = true;
    prefix = kMagicSize + 2 + 4;
    total = prefix + dict.size() + 1;
    padded = (total + 63) / 64 * 64;
  }
  dict.append(padded - total, ' ');
  dict.push_back('\n');
  std::string out(kMagic, kMagicSize);
  out.push_back(static_cast<char>(v2 ? 2 : 1));
  out.push_back(0);
  const std::uint32_t len = static_cast<std::uint32_t>(dict.size());
  out.push_back(static_cast<char>(len & 0xff));
  out.push_back(static_cast<char>((len >> 8) & 0xff));
  if (v2) {
    out.push_back(static_cast<char>((len >> 16) & 0xff));
    out.push_back(static_cast<char>((len >> 24) & 0xff));
  }
  out += dict;
  out.append(static_cast<const char*>(data), count * dtype_size(type));
  return out;
}

}  // namespace

namespace {

// Where a .npy's elements lie in its bytes, checked: the header is parsed and the body holds all
// the elements the shape needs.
struct Located {
  Header header;
  std::size_t body = 0, nbytes = 0;
};

Located locate(const std::byte* data, std::size_t size, const std::string& name) {
  if (size < kMagicSize + 4 || std::memcmp(data, kMagic, kMagicSize) != 0)
    throw FormatError(name + ": not a .npy file (bad magic)");
  const auto u8 = [&](std::size_t i) { return static_cast<std::uint32_t>(data[i]); };
  const std::uint32_t major = u8(6);
  std::size_t header_len = 0, header_start = 0;
  if (major == 1) {
    header_len = u8(8) | (u8(9) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    if (size < 12) throw FormatError(name + ": truncated .npy header");
    header_len = u8(8) | (u8(9) << 8) | (u8(10) << 16) | (u8(11) << 24);
    header_start = 12;
  } else {
    throw FormatError(name + ": unsupported .npy format version " + std::to_string(major));
  }
  if (header_start + header_len > size) throw FormatError(name + ": truncated .npy header");
  const std::string text(reinterpret_cast<const char*>(data) + header_start, header_len);
  Located out{parse_header(text, name)};
  const auto checked_nbytes = checked_array_bytes(out.header.shape, dtype_size(out.header.type));
  if (!checked_nbytes)
    throw FormatError(name + ": .npy shape " + format_shape(out.header.shape) +
                      " holds more elements than fit in 64 bits");
  out.nbytes = *checked_nbytes;
  out.body = header_start + header_len;
  if (size - out.body < out.nbytes)
    throw FormatError(name + ": truncated .npy data: shape " + format_shape(out.header.shape) +
                      " needs " + std::to_string(out.nbytes) + " bytes, file has " +
                      std::to_string(size - out.body));
  return out;
}

// Whether the stored bytes already are little-endian C order (no reordering needed).
bool stored_as_read(const Header& h) {
  return !(h.big_endian && dtype_size(h.type) > 1) && !(h.fortran_order && h.shape.size() > 1);
}

// The elements as little-endian C-order bytes.
std::vector<std::byte> normalised_bytes(const std::byte* data, const Located& at) {
  std::vector<std::byte> bytes(data + at.body, data + at.body + at.nbytes);
  const std::size_t item = dtype_size(at.header.type);
  if (at.header.big_endian && item > 1)
    for (std::size_t i = 0; i < at.nbytes; i += item) std::reverse(&bytes[i], &bytes[i] + item);
  if (at.header.fortran_order && at.header.shape.size() > 1) bytes = fortran_to_c(bytes, at.header.shape, item);
  return bytes;
}

std::string read_file(const std::filesystem::path& path) {
  // No limit of its own: the header's shape is checked against the bytes actually read.
  return read_input_file(path, std::numeric_limits<std::uint64_t>::max());
}

}  // namespace

NpyArray parse_npy(const std::byte* data, std::size_t size, const std::string& name) {
  const Located at = locate(data, size, name);
  NpyArray out;
  out.type = at.header.type;
  out.shape = at.header.shape;
  out.bytes = normalised_bytes(data, at);
  return out;
}

NpyArray read_npy(const std::filesystem::path& path) {
  const std::string raw = read_file(path);
  return parse_npy(reinterpret_cast<const std::byte*>(raw.data()), raw.size(), path.string());
}

namespace {

// Converts `bytes` (little-endian C-order elements of From) into `out`, already shaped. memcpy:
// the elements of a file need not be aligned.
template <class To, class From>
void convert(const std::byte* bytes, To* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    From v;
    std::memcpy(&v, bytes + i * sizeof(From), sizeof(From));
    out[i] = static_cast<To>(v);
  }
}

// A typed reader: `pick` maps the stored type to a converter (nullptr: not accepted, `want`
// names the accepted types). Elements already stored little-endian in C order convert straight
// from the file's bytes; others are reordered first.
template <class T>
using Converter = void (*)(const std::byte*, T*, std::size_t);

template <class T, class Pick>
xt::xarray<T> read_typed(const std::filesystem::path& path, Pick pick, const char* want) {
  const std::string raw = read_file(path);
  const auto* data = reinterpret_cast<const std::byte*>(raw.data());
  const Located at = locate(data, raw.size(), path.string());
  const Converter<T> converter = pick(at.header.type);
  if (!converter) wrong_type(path, at.header.type, want);
  auto out = xt::xarray<T>::from_shape(std::vector<std::size_t>(at.header.shape.begin(), at.header.shape.end()));
  if (stored_as_read(at.header)) {
    converter(data + at.body, out.data(), out.size());
  } else {
    const std::vector<std::byte> bytes = normalised_bytes(data, at);
    converter(bytes.data(), out.data(), out.size());
  }
  return out;
}

template <class T>
xt::xarray<T> read_floating(const std::filesystem::path& path) {
  return read_typed<T>(path, [](DType type) -> Converter<T> {
    if (type == DType::float32) return convert<T, float>;
    if (type == DType::float64) return convert<T, double>;
    return nullptr;
  }, "float32 or float64");
}

void to_bool(const std::byte* bytes, std::uint8_t* out, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) out[i] = bytes[i] != std::byte{0};
}

}  // namespace

xt::xarray<float> read_npy_float(const std::filesystem::path& path) { return read_floating<float>(path); }

xt::xarray<double> read_npy_double(const std::filesystem::path& path) { return read_floating<double>(path); }

xt::xarray<std::int64_t> read_npy_int64(const std::filesystem::path& path) {
  return read_typed<std::int64_t>(path, [](DType type) -> Converter<std::int64_t> {
    if (type == DType::int64) return convert<std::int64_t, std::int64_t>;
    if (type == DType::int32) return convert<std::int64_t, std::int32_t>;
    return nullptr;
  }, "int32 or int64");
}

xt::xarray<std::uint8_t> read_npy_bool(const std::filesystem::path& path) {
  return read_typed<std::uint8_t>(path, [](DType type) -> Converter<std::uint8_t> {
    return type == DType::boolean ? to_bool : nullptr;
  }, "bool");
}

std::string npy_bytes(DType type, const std::vector<std::size_t>& shape, const void* data) {
  return serialise(type, shape, data);
}

void write_npy(const std::filesystem::path& path, DType type, const std::vector<std::size_t>& shape,
               const void* data) {
  write_file_atomically(path, serialise(type, shape, data));
}

}  // namespace rasr::formats

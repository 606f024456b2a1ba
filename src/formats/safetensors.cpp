#include "rasr/formats/safetensors.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/formats/limits.hpp"

namespace rasr::formats {

namespace {

// "[a, b, ...]" of a header array's first eight values, each as json_excerpt quotes it.
std::string list_excerpt(const nlohmann::ordered_json& list) {
  if (!list.is_array()) return json_excerpt(list);
  std::string out = "[";
  std::size_t i = 0;
  for (const auto& v : list) {
    if (i == 8) {
      out += ", ...";
      break;
    }
    out += (i++ ? ", " : "") + json_excerpt(v);
  }
  return out + "]";
}

}  // namespace

struct SafetensorsFile::State {
  std::filesystem::path path;
  void* map = nullptr;
  std::size_t map_size = 0;
  std::vector<std::string> names;
  std::unordered_map<std::string, SafetensorsTensor> tensors;
  std::map<std::string, std::string> metadata;

  ~State() {
    if (map && map != MAP_FAILED) munmap(map, map_size);
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(path.string() + ": " + what);
  }
};

SafetensorsFile::SafetensorsFile(const std::filesystem::path& path) : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.path = path;
  std::uint64_t size = 0;
  std::FILE* file = open_input_file(path, ErrorKind::format, &size);
  s.map_size = static_cast<std::size_t>(size);
  if (s.map_size < 8) {
    std::fclose(file);
    s.fail("not a safetensors file (shorter than its 8-byte header length)");
  }
  s.map = ::mmap(nullptr, s.map_size, PROT_READ, MAP_PRIVATE, ::fileno(file), 0);
  std::fclose(file);
  if (s.map == MAP_FAILED) {
    s.map = nullptr;
    throw InputError(path.string() + ": cannot map safetensors file");
  }
  const auto* bytes = static_cast<const std::byte*>(s.map);
  std::uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | static_cast<std::uint8_t>(bytes[i]);
  if (header_len > s.map_size - 8)
    s.fail("header length " + std::to_string(header_len) + " exceeds the file size");
  if (header_len > kMaxSafetensorsHeaderBytes)
    s.fail("header length " + std::to_string(header_len) + " exceeds the limit of " +
           std::to_string(kMaxSafetensorsHeaderBytes) + " bytes");
  // ordered_json keeps the file's tensor order.
  const auto header = parse_json<FormatError, nlohmann::ordered_json>(
      std::string_view(reinterpret_cast<const char*>(bytes) + 8, static_cast<std::size_t>(header_len)),
      path.string() + ": header");
  if (!header.is_object()) s.fail("header is not a JSON object");
  const std::byte* data = bytes + 8 + header_len;
  const std::size_t data_size = s.map_size - 8 - header_len;

  struct Range {
    std::uint64_t begin, end;
    std::string name;
  };
  std::vector<Range> ranges;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const nlohmann::ordered_json& entry = it.value();
    if (name == "__metadata__") {
      if (!entry.is_object()) s.fail("__metadata__ is not an object");
      // The format's metadata is a string-to-string map, as its reference implementation reads it.
      for (auto m = entry.begin(); m != entry.end(); ++m) {
        if (!m.value().is_string())
          s.fail("__metadata__ key '" + m.key() + "' is " + json_excerpt(m.value()) + ", not a string");
        s.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    const std::string where = "tensor '" + name + "'";
    if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") ||
        !entry.contains("data_offsets"))
      s.fail(where + ": header entry needs dtype, shape and data_offsets");
    SafetensorsTensor t;
    t.name = name;
    const auto& dtype = entry["dtype"];
    bool known = false;
    if (dtype.is_string())
      known = dtype_from_safetensors(dtype.get<std::string>(), t.dtype);
    if (!known) s.fail(where + ": unsupported dtype " + json_excerpt(dtype));
    const auto& shape = entry["shape"];
    const auto& offsets = entry["data_offsets"];
    if (!shape.is_array()) s.fail(where + ": shape is not an array");
    for (const auto& d : shape) {
      if (!d.is_number_unsigned() ||
          d.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        s.fail(where + ": bad shape " + list_excerpt(shape) + " (extents must be integers from 0 to 2^63-1)");
      t.shape.push_back(static_cast<std::int64_t>(d.get<std::uint64_t>()));
    }
    if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
        !offsets[1].is_number_unsigned())
      s.fail(where + ": bad data_offsets " + list_excerpt(offsets));
    const auto begin = offsets[0].get<std::uint64_t>(), end = offsets[1].get<std::uint64_t>();
    if (begin > end || end > data_size)
      s.fail(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) + "] outside the data section (" +
             std::to_string(data_size) + " bytes)");
    t.nbytes = static_cast<std::size_t>(end - begin);
    const auto expected = checked_array_bytes(t.shape, dtype_size(t.dtype));
    if (!expected || t.nbytes != *expected)
      s.fail(where + ": " + std::to_string(t.nbytes) + " bytes but shape " +
             format_shape(t.shape) + " of " + safetensors_dtype_name(t.dtype) + " needs " +
             (expected ? std::to_string(*expected) : std::string("more than fit in 64 bits")));
    ranges.push_back({begin, end, name});
    t.data = data + begin;
    t.file_offset = 8 + header_len + begin;
    s.names.push_back(name);
    s.tensors.emplace(name, std::move(t));
  }
  // Two tensors sharing bytes would alias each other's data: the format forbids it.
  std::sort(ranges.begin(), ranges.end(), [](const Range& a, const Range& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  const Range* prev = nullptr;  // the non-empty range reaching furthest so far
  for (const Range& cur : ranges) {
    if (cur.begin == cur.end) continue;
    if (prev && cur.begin < prev->end)
      s.fail("tensor '" + cur.name + "': data_offsets [" + std::to_string(cur.begin) + ", " +
             std::to_string(cur.end) + "] overlap tensor '" + prev->name + "' [" + std::to_string(prev->begin) +
             ", " + std::to_string(prev->end) + "]");
    if (!prev || cur.end > prev->end) prev = &cur;
  }
}

SafetensorsFile::~SafetensorsFile() = default;
SafetensorsFile::SafetensorsFile(SafetensorsFile&&) noexcept = default;
SafetensorsFile& SafetensorsFile::operator=(SafetensorsFile&&) noexcept = default;

const std::filesystem::path& SafetensorsFile::path() const noexcept { return state_->path; }
const std::vector<std::string>& SafetensorsFile::names() const noexcept { return state_->names; }
bool SafetensorsFile::contains(const std::string& name) const noexcept {
  return state_->tensors.count(name) != 0;
}
const std::map<std::string, std::string>& SafetensorsFile::metadata() const noexcept {
  return state_->metadata;
}

const SafetensorsTensor& SafetensorsFile::tensor(const std::string& name) const {
  auto it = state_->tensors.find(name);
  if (it == state_->tensors.end()) state_->fail("no tensor named '" + name + "'");
  return it->second;
}

xt::xarray<float> SafetensorsFile::read_float(const std::string& name) const {
  const SafetensorsTensor& t = tensor(name);
  auto out = xt::xarray<float>::from_shape(std::vector<std::size_t>(t.shape.begin(), t.shape.end()));
  read_float(name, out.data());
  return out;
}

void SafetensorsFile::read_float(const std::string& name, float* out) const {
  const SafetensorsTensor& t = tensor(name);
  const std::size_t n = static_cast<std::size_t>(t.element_count());
  switch (t.dtype) {
    case DType::float32:
      // An empty tensor has no buffer: memcpy with a null pointer is undefined even for 0 bytes.
      if (n) std::memcpy(out, t.data, n * 4);
      break;
    case DType::float64:
      for (std::size_t i = 0; i < n; ++i) {
        double v;
        std::memcpy(&v, t.data + 8 * i, 8);
        out[i] = static_cast<float>(v);
      }
      break;
    case DType::float16:
    case DType::bfloat16:
      for (std::size_t i = 0; i < n; ++i) {
        std::uint16_t h;
        std::memcpy(&h, t.data + 2 * i, 2);
        if (t.dtype == DType::float16) {
          out[i] = half_to_float(h);
        } else {
          out[i] = bfloat16_to_float(h);
        }
      }
      break;
    default:
      state_->fail("tensor '" + name + "' has dtype " + safetensors_dtype_name(t.dtype) +
                   ", expected a floating-point type");
  }
}

void write_safetensors(const std::filesystem::path& path, const std::vector<SafetensorsEntry>& tensors,
                       const std::map<std::string, std::string>& metadata) {
  // ordered_json keeps the caller's tensor order in the header.
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::uint64_t offset = 0;
  for (const auto& t : tensors) {
    const std::size_t expected = static_cast<std::size_t>(element_count(t.shape, "write_safetensors: tensor '" + t.name + "'")) *
                                 dtype_size(t.dtype);
    if (t.bytes.size() != expected)
      throw InvalidArgument("write_safetensors: tensor '" + t.name + "' has " +
                            std::to_string(t.bytes.size()) + " bytes, shape needs " +
                            std::to_string(expected));
    header[t.name] = {{"dtype", safetensors_dtype_name(t.dtype)},
                      {"shape", t.shape},
                      {"data_offsets", {offset, offset + t.bytes.size()}}};
    offset += t.bytes.size();
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // keeps tensor data 8-byte aligned
  AtomicFile out(path);
  char len[8];
  std::uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) len[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  out.write(len, 8);
  out.write(text);
  for (const auto& t : tensors) out.write(reinterpret_cast<const char*>(t.bytes.data()), t.bytes.size());
  out.commit();
}

}  // namespace rasr::formats

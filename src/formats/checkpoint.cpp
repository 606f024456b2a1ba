// The checkpoint value tree and the torch.save zip container (pickle: see pickle.cpp).
#include "rasr/formats/checkpoint.hpp"

#include <zip.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

#include <fmt/format.h>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"

namespace rasr::formats {
namespace {

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = (h >> 15) & 1u, exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu;
  float v;
  if (exp == 0) {
    v = std::ldexp(static_cast<float>(mant), -24);
  } else if (exp == 31) {
    v = mant ? std::nanf("") : INFINITY;
  } else {
    v = std::ldexp(static_cast<float>(mant | 0x400u), static_cast<int>(exp) - 25);
  }
  return sign ? -v : v;
}

float bfloat16_to_float(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

template <class T>
T load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace

std::size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::float16:
    case DType::bfloat16:
    case DType::int16:
      return 2;
    case DType::float32:
    case DType::int32:
      return 4;
    case DType::float64:
    case DType::int64:
      return 8;
    case DType::int8:
    case DType::uint8:
    case DType::boolean:
      return 1;
  }
  return 1;
}

const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::float16: return "float16";
    case DType::bfloat16: return "bfloat16";
    case DType::float32: return "float32";
    case DType::float64: return "float64";
    case DType::int8: return "int8";
    case DType::uint8: return "uint8";
    case DType::int16: return "int16";
    case DType::int32: return "int32";
    case DType::int64: return "int64";
    case DType::boolean: return "bool";
  }
  return "?";
}

// ---------------------------------------------------------------------------------- Tensor

Tensor::Tensor(DType dtype, std::vector<std::int64_t> shape,
               std::shared_ptr<const std::vector<unsigned char>> buffer, std::size_t byte_offset)
    : dtype_(dtype), shape_(std::move(shape)), buffer_(std::move(buffer)), offset_(byte_offset) {
  for (auto d : shape_) {
    if (d < 0) throw InvalidArgument("rasr::formats::Tensor: negative extent in " + shape_string());
  }
  if (!checked_array_bytes(shape_, dtype_size(dtype_)))
    throw InvalidArgument("rasr::formats::Tensor: " + std::string(dtype_name(dtype_)) + " " + shape_string() +
                          " has more bytes than fit in 64 bits");
  const std::size_t have = buffer_ ? buffer_->size() : 0;
  if (offset_ > have || have - offset_ < nbytes()) {
    throw InvalidArgument(fmt::format("rasr::formats::Tensor: {} {} needs {} bytes, buffer has {}",
                                      dtype_name(dtype_), shape_string(), nbytes(),
                                      have > offset_ ? have - offset_ : 0));
  }
}

std::int64_t Tensor::numel() const {
  std::int64_t n = 1;
  for (auto d : shape_) n *= d;
  return n;
}

std::string Tensor::shape_string() const {
  std::string s = "[";
  for (std::size_t i = 0; i < shape_.size(); ++i) {
    if (i) s += ", ";
    s += std::to_string(shape_[i]);
  }
  return s + "]";
}

double Tensor::element(std::int64_t i) const {
  const unsigned char* p = raw() + static_cast<std::size_t>(i) * dtype_size(dtype_);
  switch (dtype_) {
    case DType::float16: return half_to_float(load<std::uint16_t>(p));
    case DType::bfloat16: return bfloat16_to_float(load<std::uint16_t>(p));
    case DType::float32: return load<float>(p);
    case DType::float64: return load<double>(p);
    case DType::int8: return load<std::int8_t>(p);
    case DType::uint8: return load<std::uint8_t>(p);
    case DType::int16: return load<std::int16_t>(p);
    case DType::int32: return load<std::int32_t>(p);
    case DType::int64: return static_cast<double>(load<std::int64_t>(p));
    case DType::boolean: return *p ? 1.0 : 0.0;
  }
  return 0.0;
}

std::vector<float> Tensor::to_float32() const {
  const std::int64_t n = numel();
  std::vector<float> out(static_cast<std::size_t>(n));
  if (dtype_ == DType::float32) {
    if (n) std::memcpy(out.data(), raw(), nbytes());
    return out;
  }
  for (std::int64_t i = 0; i < n; ++i) out[i] = static_cast<float>(element(i));
  return out;
}

std::vector<double> Tensor::to_float64() const {
  const std::int64_t n = numel();
  std::vector<double> out(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) out[i] = element(i);
  return out;
}

#define RASR_TENSOR_DATA(T, D)                                                              \
  template <>                                                                               \
  const T* Tensor::data<T>() const {                                                        \
    if (dtype_ != DType::D) {                                                               \
      throw InvalidArgument(fmt::format("rasr::formats::Tensor: requested " #D " data of a {} tensor", \
                                        dtype_name(dtype_)));                               \
    }                                                                                       \
    return reinterpret_cast<const T*>(raw());                                               \
  }
RASR_TENSOR_DATA(float, float32)
RASR_TENSOR_DATA(double, float64)
RASR_TENSOR_DATA(std::int64_t, int64)
RASR_TENSOR_DATA(std::int32_t, int32)
RASR_TENSOR_DATA(std::uint8_t, uint8)
RASR_TENSOR_DATA(std::int8_t, int8)
RASR_TENSOR_DATA(std::int16_t, int16)
#undef RASR_TENSOR_DATA

// ------------------------------------------------------------------------------------ Dict

Dict::Dict() = default;
Dict::Dict(const Dict&) = default;
Dict::Dict(Dict&&) noexcept = default;
Dict& Dict::operator=(const Dict&) = default;
Dict& Dict::operator=(Dict&&) noexcept = default;
Dict::~Dict() = default;

const Value* Dict::find(std::string_view key) const {
  auto it = index_.find(std::string(key));
  return it == index_.end() ? nullptr : &entries_[it->second].second;
}

Value* Dict::find(std::string_view key) {
  auto it = index_.find(std::string(key));
  return it == index_.end() ? nullptr : &entries_[it->second].second;
}

void Dict::insert(std::string key, Value value) {
  if (auto it = index_.find(key); it != index_.end()) {
    entries_[it->second].second = std::move(value);
    return;
  }
  index_.emplace(key, entries_.size());
  entries_.emplace_back(std::move(key), std::move(value));
}

bool Dict::erase(std::string_view key) {
  auto it = index_.find(std::string(key));
  if (it == index_.end()) return false;
  entries_.erase(entries_.begin() + static_cast<std::ptrdiff_t>(it->second));
  reindex();
  return true;
}

void Dict::reindex() {
  index_.clear();
  for (std::size_t i = 0; i < entries_.size(); ++i) index_.emplace(entries_[i].first, i);
}

std::vector<std::string> Dict::keys() const {
  std::vector<std::string> out;
  out.reserve(entries_.size());
  for (const auto& e : entries_) out.push_back(e.first);
  return out;
}

// ----------------------------------------------------------------------------------- Value

Value Value::from_bool(bool v) {
  Value x;
  x.kind_ = Kind::boolean;
  x.bool_ = v;
  return x;
}
Value Value::from_int(std::int64_t v) {
  Value x;
  x.kind_ = Kind::integer;
  x.int_ = v;
  return x;
}
Value Value::from_float(double v) {
  Value x;
  x.kind_ = Kind::floating;
  x.float_ = v;
  return x;
}
Value Value::from_string(std::string v) {
  Value x;
  x.kind_ = Kind::string;
  x.text_ = std::make_shared<const std::string>(std::move(v));
  return x;
}
Value Value::from_bytes(std::string v) {
  Value x = from_string(std::move(v));
  x.kind_ = Kind::bytes;
  return x;
}
Value Value::from_list(std::vector<Value> items) {
  Value x;
  x.kind_ = Kind::list;
  x.items_ = std::make_shared<std::vector<Value>>(std::move(items));
  return x;
}
Value Value::from_tuple(std::vector<Value> items) {
  Value x = from_list(std::move(items));
  x.kind_ = Kind::tuple;
  return x;
}
Value Value::from_dict(Dict dict) {
  Value x;
  x.kind_ = Kind::dict;
  x.dict_ = std::make_shared<Dict>(std::move(dict));
  return x;
}
Value Value::from_tensor(Tensor t) {
  Value x;
  x.kind_ = Kind::tensor;
  x.tensor_ = std::make_shared<const Tensor>(std::move(t));
  return x;
}
Value Value::from_ndarray(Tensor t) {
  Value x = from_tensor(std::move(t));
  x.kind_ = Kind::ndarray;
  return x;
}

const char* Value::kind_name(Kind kind) {
  switch (kind) {
    case Kind::none: return "None";
    case Kind::boolean: return "bool";
    case Kind::integer: return "int";
    case Kind::floating: return "float";
    case Kind::string: return "str";
    case Kind::bytes: return "bytes";
    case Kind::list: return "list";
    case Kind::tuple: return "tuple";
    case Kind::dict: return "dict";
    case Kind::tensor: return "tensor";
    case Kind::ndarray: return "ndarray";
  }
  return "?";
}

const std::string& Value::origin() const {
  static const std::string unknown = "<checkpoint>";
  return origin_ ? *origin_ : unknown;
}

std::string Value::where() const {
  return origin() + ": " + (path_.empty() ? std::string("<root>") : path_);
}

void Value::kind_error(const char* expected) const {
  std::string found = kind_name(kind_);
  if (is_array()) found += " " + std::string(dtype_name(tensor_->dtype())) + tensor_->shape_string();
  throw ConfigError(fmt::format("{}: expected {}, found {}", where(), expected, found));
}

bool Value::is_number() const {
  switch (kind_) {
    case Kind::boolean:
    case Kind::integer:
    case Kind::floating:
      return true;
    case Kind::tensor:
    case Kind::ndarray:
      return tensor_->numel() == 1;
    default:
      return false;
  }
}

bool Value::as_bool() const {
  if (kind_ == Kind::boolean) return bool_;
  if (kind_ == Kind::integer && (int_ == 0 || int_ == 1)) return int_ == 1;
  kind_error("bool");
}

std::int64_t Value::as_int() const {
  if (kind_ == Kind::integer) return int_;
  if (kind_ == Kind::boolean) return bool_ ? 1 : 0;
  if (kind_ == Kind::floating && std::nearbyint(float_) == float_ && std::fabs(float_) < 9.0e15) {
    return static_cast<std::int64_t>(float_);
  }
  if (is_array() && tensor_->numel() == 1) {
    const double v = tensor_->element(0);
    if (std::nearbyint(v) == v) return static_cast<std::int64_t>(v);
  }
  kind_error("int");
}

double Value::as_double() const {
  switch (kind_) {
    case Kind::floating: return float_;
    case Kind::integer: return static_cast<double>(int_);
    case Kind::boolean: return bool_ ? 1.0 : 0.0;
    case Kind::tensor:
    case Kind::ndarray:
      if (tensor_->numel() == 1) return tensor_->element(0);
      break;
    default:
      break;
  }
  kind_error("a number");
}

const std::string& Value::as_string() const {
  if (kind_ != Kind::string) kind_error("str");
  return *text_;
}

const std::string& Value::as_bytes() const {
  if (kind_ != Kind::bytes) kind_error("bytes");
  return *text_;
}

const std::vector<Value>& Value::items() const {
  if (kind_ != Kind::list && kind_ != Kind::tuple) kind_error("list or tuple");
  return *items_;
}

const Dict& Value::dict() const {
  if (kind_ != Kind::dict) kind_error("dict");
  return *dict_;
}

Dict& Value::dict() {
  if (kind_ != Kind::dict) kind_error("dict");
  // Copy on write: a Value copied from another must not change the original.
  if (dict_.use_count() > 1) dict_ = std::make_shared<Dict>(*dict_);
  return *dict_;
}

const Tensor& Value::tensor() const {
  if (kind_ != Kind::tensor) kind_error("tensor");
  return *tensor_;
}

const Tensor& Value::array() const {
  if (!is_array()) kind_error("tensor or ndarray");
  return *tensor_;
}

const Tensor& Value::array(std::initializer_list<std::int64_t> expected_shape) const {
  const Tensor& t = array();
  bool ok = t.dim() == expected_shape.size();
  std::string want = "[";
  std::size_t i = 0;
  for (auto d : expected_shape) {
    if (i) want += ", ";
    want += d < 0 ? std::string("*") : std::to_string(d);
    if (ok && d >= 0 && t.shape()[i] != d) ok = false;
    ++i;
  }
  want += "]";
  if (!ok) {
    throw ConfigError(
        fmt::format("{}: expected shape {}, found {}", where(), want, t.shape_string()));
  }
  return t;
}

const Value* Value::find(std::string_view key) const {
  if (kind_ != Kind::dict) kind_error("dict");
  return dict_->find(key);
}

const Value& Value::at(std::string_view key) const {
  if (const Value* v = find(key)) return *v;
  throw ConfigError(fmt::format("{}: missing key '{}'", where(), key));
}

const Value& Value::at(std::size_t index) const {
  const auto& v = items();
  if (index >= v.size()) {
    throw ConfigError(fmt::format("{}: index {} out of range (size {})", where(), index, v.size()));
  }
  return v[index];
}

std::size_t Value::size() const {
  if (kind_ == Kind::dict) return dict_->size();
  return items().size();
}

std::vector<double> Value::to_doubles() const {
  if (is_array()) return tensor_->to_float64();
  if (kind_ != Kind::list && kind_ != Kind::tuple) kind_error("a list of numbers or an array");
  std::vector<double> out;
  out.reserve(items_->size());
  for (const Value& v : *items_) {
    if (!v.is_number()) v.kind_error("a number");
    out.push_back(v.as_double());
  }
  return out;
}

std::vector<float> Value::to_floats() const {
  if (is_array()) return tensor_->to_float32();
  std::vector<double> d = to_doubles();
  return std::vector<float>(d.begin(), d.end());
}

std::vector<std::string> Value::to_strings() const {
  std::vector<std::string> out;
  out.reserve(items().size());
  for (const Value& v : *items_) out.push_back(v.as_string());
  return out;
}

void Value::set_location(const std::string& path, const std::shared_ptr<const std::string>& origin) {
  path_ = path;
  origin_ = origin;
  const std::string prefix = path.empty() ? std::string() : path + "/";
  if (kind_ == Kind::list || kind_ == Kind::tuple) {
    if (items_.use_count() > 1) items_ = std::make_shared<std::vector<Value>>(*items_);
    for (std::size_t i = 0; i < items_->size(); ++i) {
      (*items_)[i].set_location(prefix + std::to_string(i), origin);
    }
  } else if (kind_ == Kind::dict) {
    if (dict_.use_count() > 1) dict_ = std::make_shared<Dict>(*dict_);
    for (const std::string& key : dict_->keys()) dict_->find(key)->set_location(prefix + key, origin);
  }
}

std::vector<std::pair<std::string, const Tensor*>> list_arrays(const Value& root) {
  std::vector<std::pair<std::string, const Tensor*>> out;
  std::function<void(const Value&)> walk = [&](const Value& v) {
    switch (v.kind()) {
      case Value::Kind::tensor:
      case Value::Kind::ndarray:
        out.emplace_back(v.path(), &v.array());
        break;
      case Value::Kind::list:
      case Value::Kind::tuple:
        for (const Value& item : v.items()) walk(item);
        break;
      case Value::Kind::dict:
        for (const auto& entry : v.dict()) walk(entry.second);
        break;
      default:
        break;
    }
  };
  walk(root);
  return out;
}

// ---------------------------------------------------------------------------- zip container

namespace {

struct ZipCloser {
  void operator()(zip_t* z) const { zip_discard(z); }
};

std::string zip_error_text(int code) {
  zip_error_t err;
  zip_error_init_with_code(&err, code);
  std::string text = zip_error_strerror(&err);
  zip_error_fini(&err);
  return text;
}

class Archive {
 public:
  explicit Archive(const std::filesystem::path& path) : name_(path.string()) {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw FormatError(name_ + ": cannot open checkpoint file");
    char magic[4] = {0, 0, 0, 0};
    probe.read(magic, 4);
    if (probe.gcount() < 4 || std::memcmp(magic, "PK\x03\x04", 4) != 0) {
      const bool legacy = probe.gcount() >= 2 && static_cast<unsigned char>(magic[0]) == 0x80;
      throw FormatError(name_ + ": not a torch.save zip archive (bad magic" +
                        std::string(legacy ? "; a legacy pre-1.6 torch.save pickle is not supported"
                                           : "") +
                        ")");
    }
    int code = 0;
    zip_t* z = zip_open(name_.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
    if (!z) {
      throw FormatError(fmt::format("{}: cannot read zip archive: {} (truncated or corrupt?)",
                                    name_, zip_error_text(code)));
    }
    zip_.reset(z);
  }

  const std::string& name() const { return name_; }

  // Finds <prefix>data.pkl; torch writes one top-level folder named after the file stem.
  std::string find_pickle() {
    const zip_int64_t n = zip_get_num_entries(zip_.get(), 0);
    std::string found;
    for (zip_int64_t i = 0; i < n; ++i) {
      const char* entry = zip_get_name(zip_.get(), static_cast<zip_uint64_t>(i), 0);
      if (!entry) continue;
      std::string_view e(entry);
      if (e == "data.pkl" || (e.size() > 9 && e.substr(e.size() - 9) == "/data.pkl" &&
                              e.find('/') == e.size() - 9)) {
        if (!found.empty()) {
          throw FormatError(fmt::format("{}: two pickles in one archive ({} and {})", name_,
                                        found, e));
        }
        found = std::string(e);
      }
    }
    if (found.empty()) throw FormatError(name_ + ": zip archive has no data.pkl (not a torch.save file)");
    prefix_ = found.substr(0, found.size() - 8);
    return found;
  }

  const std::string& prefix() const { return prefix_; }

  bool has(const std::string& entry) {
    return zip_name_locate(zip_.get(), entry.c_str(), 0) >= 0;
  }

  std::shared_ptr<std::vector<unsigned char>> read(const std::string& entry) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat(zip_.get(), entry.c_str(), 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE)) {
      throw FormatError(fmt::format("{}: missing archive record '{}'", name_, entry));
    }
    // Deflate expands at most ~1032:1; a record declaring more than that (or more than its
    // stored bytes when uncompressed) is corrupt or hostile, and must not claim the memory.
    if (st.valid & ZIP_STAT_COMP_SIZE) {
      const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
      if (stored ? st.size != st.comp_size : st.size / 1100 > st.comp_size + 4) {
        throw FormatError(fmt::format("{}: archive record '{}' declares {} bytes from {} compressed (corrupt?)",
                                      name_, entry, st.size, st.comp_size));
      }
    }
    auto buf = std::make_shared<std::vector<unsigned char>>(static_cast<std::size_t>(st.size));
    zip_file_t* f = zip_fopen(zip_.get(), entry.c_str(), 0);
    if (!f) {
      throw FormatError(fmt::format("{}: cannot open archive record '{}': {}", name_, entry,
                                    zip_strerror(zip_.get())));
    }
    zip_int64_t got = st.size ? zip_fread(f, buf->data(), st.size) : 0;
    // One more read reaches the end of the record, where libzip verifies its CRC.
    unsigned char probe = 0;
    if (got >= 0 && static_cast<zip_uint64_t>(got) == st.size && zip_fread(f, &probe, 1) != 0) got = -1;
    std::string err = got < 0 ? zip_file_strerror(f) : "";
    // zip_fclose reports CRC mismatches found at the end of the record.
    const int close_rc = zip_fclose(f);
    if (got < 0 || static_cast<zip_uint64_t>(got) != st.size || close_rc != 0) {
      if (err.empty()) err = close_rc != 0 ? zip_error_text(close_rc) : "short read";
      throw FormatError(fmt::format("{}: cannot read archive record '{}': {} (truncated or corrupt?)",
                                    name_, entry, err));
    }
    return buf;
  }

 private:
  std::string name_;
  std::string prefix_;
  std::unique_ptr<zip_t, ZipCloser> zip_;
};

}  // namespace

Value load_torch_checkpoint(const std::filesystem::path& path) {
  Archive archive(path);
  const std::string pickle_entry = archive.find_pickle();
  const std::string byteorder_entry = archive.prefix() + "byteorder";
  if (archive.has(byteorder_entry)) {
    auto order = archive.read(byteorder_entry);
    const std::string text(order->begin(), order->end());
    if (text != "little") {
      throw FormatError(fmt::format("{}: byteorder '{}' is not supported (little-endian only)",
                                    archive.name(), text));
    }
  }
  const auto pickle = archive.read(pickle_entry);
  std::map<std::string, std::shared_ptr<const std::vector<unsigned char>>> cache;
  StorageLoader storage = [&](const std::string& key) {
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    const std::string entry = archive.prefix() + "data/" + key;
    if (!archive.has(entry)) {
      throw FormatError(fmt::format("{}: tensor storage record '{}' is missing", archive.name(), entry));
    }
    std::shared_ptr<const std::vector<unsigned char>> bytes = archive.read(entry);
    cache.emplace(key, bytes);
    return bytes;
  };
  return parse_torch_pickle(
      std::string_view(reinterpret_cast<const char*>(pickle->data()), pickle->size()), storage,
      archive.name());
}

}  // namespace rasr::formats

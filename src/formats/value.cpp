// The checkpoint value tree: tensors, dicts and Python values, shared by the torch.save reader
// (checkpoint.cpp, pickle.cpp) and writer (checkpoint_writer.cpp).
#include "rasr/formats/value.hpp"

#include <cmath>
#include <cstring>
#include <functional>

#include <fmt/format.h>

#include "rasr/checked.hpp"
#include "rasr/error.hpp"

namespace rasr::formats {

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

Value& Dict::insert(std::string key, Value value) {
  if (auto it = index_.find(key); it != index_.end()) {
    entries_[it->second].second = std::move(value);
    return entries_[it->second].second;
  }
  index_.emplace(key, entries_.size());
  entries_.emplace_back(std::move(key), std::move(value));
  return entries_.back().second;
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

// Every factory starts from an empty value of its class; only the payload differs.
Value Value::of_kind(Kind kind) {
  Value x;
  x.kind_ = kind;
  return x;
}
Value Value::from_bool(bool v) { Value x = of_kind(Kind::boolean); x.bool_ = v; return x; }
Value Value::from_int(std::int64_t v) { Value x = of_kind(Kind::integer); x.int_ = v; return x; }
Value Value::from_float(double v) { Value x = of_kind(Kind::floating); x.float_ = v; return x; }
Value Value::from_string(std::string v) {
  Value x = of_kind(Kind::string);
  x.text_ = std::make_shared<const std::string>(std::move(v));
  return x;
}
Value Value::from_bytes(std::string v) {
  Value x = from_string(std::move(v));
  x.kind_ = Kind::bytes;
  return x;
}
Value Value::from_list(std::vector<Value> items) {
  Value x = of_kind(Kind::list);
  x.items_ = std::make_shared<std::vector<Value>>(std::move(items));
  return x;
}
Value Value::from_tuple(std::vector<Value> items) {
  Value x = from_list(std::move(items));
  x.kind_ = Kind::tuple;
  return x;
}
Value Value::from_dict(Dict dict, Kind mapping) {
  if (mapping != Kind::dict && mapping != Kind::ordered_dict && mapping != Kind::argparse_namespace) {
    throw InvalidArgument(std::string("formats::Value::from_dict: ") + kind_name(mapping) + " is not a mapping");
  }
  Value x = of_kind(mapping);
  x.dict_ = std::make_shared<Dict>(std::move(dict));
  return x;
}
Value Value::from_tensor(Tensor t) {
  Value x = of_kind(Kind::tensor);
  x.tensor_ = std::make_shared<const Tensor>(std::move(t));
  return x;
}
Value Value::from_ndarray(Tensor t) {
  Value x = from_tensor(std::move(t));
  x.kind_ = Kind::ndarray;
  return x;
}
Value Value::from_numpy_scalar(Tensor t) {
  if (t.dim() != 0) throw InvalidArgument("formats::Value::from_numpy_scalar: shape " + t.shape_string() + " is not []");
  Value x = from_tensor(std::move(t));
  x.kind_ = Kind::numpy_scalar;
  return x;
}
namespace {
template <class T, class Make>
Value list_of(const std::vector<T>& items, Make make) {
  std::vector<Value> out;
  out.reserve(items.size());
  for (const auto& item : items) out.push_back(make(item));
  return Value::from_list(std::move(out));
}
}  // namespace
Value Value::from_strings(const std::vector<std::string>& items) {
  return list_of(items, [](const std::string& s) { return from_string(s); });
}
Value Value::from_floats(const std::vector<double>& items) {
  return list_of(items, [](double v) { return from_float(v); });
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
    case Kind::ordered_dict: return "OrderedDict";
    case Kind::argparse_namespace: return "argparse.Namespace";
    case Kind::tensor: return "tensor";
    case Kind::ndarray: return "ndarray";
    case Kind::numpy_scalar: return "numpy scalar";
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

bool Value::is_dict() const {
  return kind_ == Kind::dict || kind_ == Kind::ordered_dict || kind_ == Kind::argparse_namespace;
}

bool Value::is_array() const {
  return kind_ == Kind::tensor || kind_ == Kind::ndarray || kind_ == Kind::numpy_scalar;
}

bool Value::is_number() const {
  switch (kind_) {
    case Kind::boolean:
    case Kind::integer:
    case Kind::floating:
      return true;
    default:
      return is_array() && tensor_->numel() == 1;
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
    default:
      if (is_array() && tensor_->numel() == 1) return tensor_->element(0);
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
  if (!is_dict()) kind_error("dict");
  return *dict_;
}

Dict& Value::dict() {
  if (!is_dict()) kind_error("dict");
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
  if (!is_dict()) kind_error("dict");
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
  if (is_dict()) return dict_->size();
  return items().size();
}

Value& Value::set(std::string key, Value value) {
  if (!is_dict()) throw InvalidArgument(fmt::format("{}: set('{}') on a {}, not a mapping", where(), key, kind_name(kind_)));
  return dict().insert(std::move(key), std::move(value));
}

void Value::push_back(Value value) {
  if (kind_ != Kind::list && kind_ != Kind::tuple) {
    throw InvalidArgument(fmt::format("{}: push_back on a {}, not a list or tuple", where(), kind_name(kind_)));
  }
  // Copy on write, as dict(): a Value copied from another must not change the original.
  if (items_.use_count() > 1) items_ = std::make_shared<std::vector<Value>>(*items_);
  items_->push_back(std::move(value));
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
  } else if (is_dict()) {
    if (dict_.use_count() > 1) dict_ = std::make_shared<Dict>(*dict_);
    for (const std::string& key : dict_->keys()) dict_->find(key)->set_location(prefix + key, origin);
  }
}

std::vector<std::pair<std::string, const Tensor*>> list_arrays(const Value& root) {
  std::vector<std::pair<std::string, const Tensor*>> out;
  std::function<void(const Value&)> walk = [&](const Value& v) {
    if (v.is_array()) {
      out.emplace_back(v.path(), &v.array());
    } else if (v.kind() == Value::Kind::list || v.kind() == Value::Kind::tuple) {
      for (const Value& item : v.items()) walk(item);
    } else if (v.is_dict()) {
      for (const auto& entry : v.dict()) walk(entry.second);
    }
  };
  walk(root);
  return out;
}

// -------------------------------------------------------------------------- first_difference

namespace {

std::string child(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "/" + key;
}

std::string difference(const Value& a, const Value& b, const std::string& path) {
  const std::string here = path.empty() ? "<root>" : path;
  if (a.kind() != b.kind()) {
    return fmt::format("{}: {} vs {}", here, Value::kind_name(a.kind()), Value::kind_name(b.kind()));
  }
  switch (a.kind()) {
    case Value::Kind::none:
      return {};
    case Value::Kind::boolean:
      return a.as_bool() == b.as_bool() ? std::string() : fmt::format("{}: {} vs {}", here, a.as_bool(), b.as_bool());
    case Value::Kind::integer:
      return a.as_int() == b.as_int() ? std::string() : fmt::format("{}: {} vs {}", here, a.as_int(), b.as_int());
    case Value::Kind::floating: {
      const double x = a.as_double(), y = b.as_double();
      return std::memcmp(&x, &y, sizeof x) == 0 ? std::string() : fmt::format("{}: {} vs {}", here, x, y);
    }
    case Value::Kind::string:
      return a.as_string() == b.as_string() ? std::string()
                                             : fmt::format("{}: '{}' vs '{}'", here, a.as_string(), b.as_string());
    case Value::Kind::bytes:
      return a.as_bytes() == b.as_bytes() ? std::string() : here + ": bytes differ";
    case Value::Kind::list:
    case Value::Kind::tuple: {
      if (a.size() != b.size()) return fmt::format("{}: {} vs {} items", here, a.size(), b.size());
      for (std::size_t i = 0; i < a.size(); ++i) {
        std::string d = difference(a.at(i), b.at(i), child(path, std::to_string(i)));
        if (!d.empty()) return d;
      }
      return {};
    }
    case Value::Kind::dict:
    case Value::Kind::ordered_dict:
    case Value::Kind::argparse_namespace: {
      if (a.size() != b.size()) return fmt::format("{}: {} vs {} keys", here, a.size(), b.size());
      auto x = a.dict().begin();
      for (auto y = b.dict().begin(); y != b.dict().end(); ++x, ++y) {
        if (x->first != y->first) return fmt::format("{}: key '{}' vs '{}'", here, x->first, y->first);
        std::string d = difference(x->second, y->second, child(path, x->first));
        if (!d.empty()) return d;
      }
      return {};
    }
    case Value::Kind::tensor:
    case Value::Kind::ndarray:
    case Value::Kind::numpy_scalar: {
      const Tensor& x = a.array();
      const Tensor& y = b.array();
      if (x.dtype() != y.dtype() || x.shape() != y.shape()) {
        return fmt::format("{}: {} {} vs {} {}", here, dtype_name(x.dtype()), x.shape_string(),
                           dtype_name(y.dtype()), y.shape_string());
      }
      return x.nbytes() == 0 || std::memcmp(x.raw(), y.raw(), x.nbytes()) == 0 ? std::string()
                                                                                 : here + ": array values differ";
    }
  }
  return {};
}

}  // namespace

std::string first_difference(const Value& a, const Value& b) { return difference(a, b, ""); }

}  // namespace rasr::formats

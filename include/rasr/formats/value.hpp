#pragma once
// The value tree of a torch.save checkpoint: what rasr::formats::load_torch_checkpoint returns and
// what rasr::formats::save_torch_checkpoint writes. Each node records its Python class (dict,
// collections.OrderedDict, argparse.Namespace, list, tuple, str, bytes, int, float, bool, None,
// torch tensor, numpy array, numpy scalar), so a file read and written again keeps its classes.
//
//   const auto ckpt = rasr::formats::load_torch_checkpoint("head.pt");
//   const rasr::formats::Tensor& w = ckpt.at("model_state_dict").at("proj.weight").tensor();
//   std::vector<float> mean = ckpt.at("mean").to_floats();
//
//   using rasr::formats::Value;
//   Value state = Value::from_dict({}, Value::Kind::ordered_dict);
//   state.set("proj.weight", Value::from_tensor(rasr::formats::Tensor::from_values({256, 422}, w)));
//   Value root = Value::from_dict();
//   root.set("model_state_dict", state);
//   root.set("feature_names", Value::from_strings(names));
//
// A loaded Value knows its key path ("model_state_dict/proj.weight") and its file, and accessor
// failures (missing key, wrong kind, wrong shape) throw rasr::ConfigError naming both. Dict keys
// are str; int keys (optimizer state {0: ...}) become their decimal text.
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rasr/formats/tensor.hpp"

namespace rasr::formats {

class Value;

// Ordered dict with string keys (Python insertion order). A repeated key replaces the earlier
// value in place, as in Python.
class Dict {
 public:
  using Entry = std::pair<std::string, Value>;
  Dict();
  Dict(const Dict&);
  Dict(Dict&&) noexcept;
  Dict& operator=(const Dict&);
  Dict& operator=(Dict&&) noexcept;
  ~Dict();

  std::size_t size() const { return entries_.size(); }
  bool empty() const { return entries_.empty(); }
  const Value* find(std::string_view key) const;
  Value* find(std::string_view key);
  bool contains(std::string_view key) const { return find(key) != nullptr; }
  // Returns the stored value.
  Value& insert(std::string key, Value value);
  bool erase(std::string_view key);
  std::vector<std::string> keys() const;
  std::vector<Entry>::const_iterator begin() const { return entries_.begin(); }
  std::vector<Entry>::const_iterator end() const { return entries_.end(); }

 private:
  void reindex();
  std::vector<Entry> entries_;
  std::unordered_map<std::string, std::size_t> index_;
};

// One node of a checkpoint.
class Value {
 public:
  // The node's Python class. The three mappings answer the dict accessors alike, the three
  // arrays the array accessors; the class decides only what the writer emits.
  enum class Kind {
    none,
    boolean,
    integer,
    floating,
    string,
    bytes,
    list,
    tuple,
    dict,
    ordered_dict,        // collections.OrderedDict (state dicts)
    argparse_namespace,  // argparse.Namespace (training arguments)
    tensor,              // torch.Tensor (or nn.Parameter)
    ndarray,             // numpy.ndarray
    numpy_scalar,        // numpy.float32(...) and friends: shape []
  };

  Value() = default;  // None
  static Value from_bool(bool v);
  static Value from_int(std::int64_t v);
  static Value from_float(double v);
  static Value from_string(std::string v);
  static Value from_bytes(std::string v);
  static Value from_list(std::vector<Value> items = {});
  static Value from_tuple(std::vector<Value> items = {});
  // `mapping` is Kind::dict, Kind::ordered_dict or Kind::argparse_namespace.
  static Value from_dict(Dict dict = {}, Kind mapping = Kind::dict);
  static Value from_tensor(Tensor t);
  static Value from_ndarray(Tensor t);
  static Value from_numpy_scalar(Tensor t);  // shape [] only
  // Lists of str / of Python floats.
  static Value from_strings(const std::vector<std::string>& items);
  static Value from_floats(const std::vector<double>& items);

  Kind kind() const { return kind_; }
  // "dict", "OrderedDict", "argparse.Namespace", "tensor", "numpy scalar", ...
  static const char* kind_name(Kind kind);
  bool is_none() const { return kind_ == Kind::none; }
  bool is_dict() const;    // dict, OrderedDict or argparse.Namespace
  bool is_array() const;   // tensor, ndarray or numpy scalar
  bool is_number() const;  // bool, int, float, or a one-element numeric array

  // Typed access; each throws rasr::ConfigError "<file>: <path>: expected ..., found ...".
  bool as_bool() const;
  std::int64_t as_int() const;     // int or bool (a float with an integral value too)
  double as_double() const;        // bool, int, float, one-element array
  const std::string& as_string() const;
  const std::string& as_bytes() const;
  const std::vector<Value>& items() const;  // list or tuple
  const Dict& dict() const;                 // any mapping
  Dict& dict();
  const Tensor& tensor() const;   // torch tensor only
  const Tensor& array() const;    // tensor, ndarray or numpy scalar
  // array() checked against an expected shape; -1 matches any extent.
  const Tensor& array(std::initializer_list<std::int64_t> expected_shape) const;

  // Dict lookup: at() throws ConfigError naming the missing key and its parent path.
  const Value& at(std::string_view key) const;
  const Value* find(std::string_view key) const;
  bool contains(std::string_view key) const { return find(key) != nullptr; }
  // List/tuple element.
  const Value& at(std::size_t index) const;
  std::size_t size() const;  // elements of a list/tuple/mapping

  // Building: set() inserts into a mapping (a repeated key replaces the value in place) and
  // returns the stored value; push_back() appends to a list or tuple. Both throw
  // rasr::InvalidArgument on another kind.
  Value& set(std::string key, Value value);
  void push_back(Value value);

  // Numbers in a list/tuple, a 1-D (or any) array: flattened, converted.
  std::vector<float> to_floats() const;
  std::vector<double> to_doubles() const;
  std::vector<std::string> to_strings() const;  // list/tuple of str

  // Where this value sits: "" for the root, "model_state_dict/proj.weight" below.
  const std::string& path() const { return path_; }
  // The file it came from (or the origin given to parse_torch_pickle).
  const std::string& origin() const;
  // "<origin>: <path>" for messages (path "<root>" at the top).
  std::string where() const;

  // Sets path and origin on this value and everything below it (done by the loaders).
  void set_location(const std::string& path, const std::shared_ptr<const std::string>& origin);

 private:
  [[noreturn]] void kind_error(const char* expected) const;
  static Value of_kind(Kind kind);

  Kind kind_ = Kind::none;
  bool bool_ = false;
  std::int64_t int_ = 0;
  double float_ = 0.0;
  std::shared_ptr<const std::string> text_;
  std::shared_ptr<std::vector<Value>> items_;
  std::shared_ptr<Dict> dict_;
  std::shared_ptr<const Tensor> tensor_;
  std::string path_;
  std::shared_ptr<const std::string> origin_;
};

// The first place where two trees differ, as "<path>: <what differs>" ("" when they are the
// same): class, keys and their order, list lengths, scalars, and arrays' dtype, shape and bytes.
// Floats compare by their bits (NaN equals itself, 0.0 differs from -0.0); path and origin are
// not compared.
std::string first_difference(const Value& a, const Value& b);

// Flattens every array below `root` into ("a/b/c", tensor) pairs in tree order; a state-dict
// listing for comparisons and reports.
std::vector<std::pair<std::string, const Tensor*>> list_arrays(const Value& root);

template <>
const float* Tensor::data<float>() const;
template <>
const double* Tensor::data<double>() const;
template <>
const std::int64_t* Tensor::data<std::int64_t>() const;
template <>
const std::int32_t* Tensor::data<std::int32_t>() const;
template <>
const std::uint8_t* Tensor::data<std::uint8_t>() const;
template <>
const std::int8_t* Tensor::data<std::int8_t>() const;
template <>
const std::int16_t* Tensor::data<std::int16_t>() const;

}  // namespace rasr::formats

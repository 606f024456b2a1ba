#pragma once
// Reading PyTorch `torch.save` checkpoints (zip archives: <prefix>/data.pkl + <prefix>/data/<n>)
// without Python or LibTorch. The pickle is run by a small, strict interpreter that knows only
// what model checkpoints contain: dicts (OrderedDict and argparse.Namespace become dicts), lists,
// tuples, str, bytes, int, float, bool, None, torch tensors and numpy arrays/scalars. Anything
// else is a rasr::FormatError naming the opcode or global; nothing is ever executed.
//
//   const auto ckpt = rasr::formats::load_torch_checkpoint("head.pt");
//   const rasr::formats::Tensor& w = ckpt.at("model_state_dict").at("proj.weight").tensor();
//   std::vector<float> mean = ckpt.at("mean").to_floats();
//
// Every Value knows its key path ("model_state_dict/proj.weight") and its file, and accessor
// failures (missing key, wrong kind, wrong shape) throw rasr::ConfigError naming both.
// Dict keys are str; int keys (optimizer state {0: ...}) become their decimal text. An
// OrderedDict's attributes (state_dict()._metadata) are not items and are dropped.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace rasr::formats {

enum class DType : std::uint8_t {
  float16,
  bfloat16,
  float32,
  float64,
  int8,
  uint8,
  int16,
  int32,
  int64,
  boolean
};

std::size_t dtype_size(DType dtype);
// "float32", "int64", ...
const char* dtype_name(DType dtype);

// A dense array in C (row-major) order. Strides and storage offsets of the checkpoint are
// resolved when loading; contiguous tensors share the storage record's buffer (no copy).
class Tensor {
 public:
  Tensor() = default;
  // `bytes` must hold exactly numel(shape) * dtype_size(dtype) bytes from `byte_offset` on.
  Tensor(DType dtype, std::vector<std::int64_t> shape,
         std::shared_ptr<const std::vector<unsigned char>> buffer, std::size_t byte_offset = 0);

  DType dtype() const { return dtype_; }
  const std::vector<std::int64_t>& shape() const { return shape_; }
  std::size_t dim() const { return shape_.size(); }
  std::int64_t numel() const;
  std::size_t nbytes() const { return static_cast<std::size_t>(numel()) * dtype_size(dtype_); }
  const unsigned char* raw() const { return buffer_ ? buffer_->data() + offset_ : nullptr; }

  // Typed element pointer; throws rasr::InvalidArgument when T does not match dtype().
  template <class T>
  const T* data() const;

  // All elements converted to float / double (any numeric dtype; bool -> 0/1).
  std::vector<float> to_float32() const;
  std::vector<double> to_float64() const;
  // Element i (flat, C order) as double.
  double element(std::int64_t i) const;

  // "[256, 422]"
  std::string shape_string() const;

 private:
  DType dtype_ = DType::float32;
  std::vector<std::int64_t> shape_;
  std::shared_ptr<const std::vector<unsigned char>> buffer_;
  std::size_t offset_ = 0;
};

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
  void insert(std::string key, Value value);
  bool erase(std::string_view key);
  std::vector<std::string> keys() const;
  std::vector<Entry>::const_iterator begin() const { return entries_.begin(); }
  std::vector<Entry>::const_iterator end() const { return entries_.end(); }

 private:
  void reindex();
  std::vector<Entry> entries_;
  std::unordered_map<std::string, std::size_t> index_;
};

// One node of a loaded checkpoint.
class Value {
 public:
  enum class Kind { none, boolean, integer, floating, string, bytes, list, tuple, dict, tensor, ndarray };

  Value() = default;  // None
  static Value from_bool(bool v);
  static Value from_int(std::int64_t v);
  static Value from_float(double v);
  static Value from_string(std::string v);
  static Value from_bytes(std::string v);
  static Value from_list(std::vector<Value> items);
  static Value from_tuple(std::vector<Value> items);
  static Value from_dict(Dict dict);
  static Value from_tensor(Tensor t);   // torch tensor
  static Value from_ndarray(Tensor t);  // numpy array or numpy scalar (shape [])

  Kind kind() const { return kind_; }
  static const char* kind_name(Kind kind);
  bool is_none() const { return kind_ == Kind::none; }
  bool is_dict() const { return kind_ == Kind::dict; }
  bool is_array() const { return kind_ == Kind::tensor || kind_ == Kind::ndarray; }
  bool is_number() const;  // bool, int, float, or a one-element numeric array

  // Typed access; each throws rasr::ConfigError "<file>: <path>: expected ..., found ...".
  bool as_bool() const;
  std::int64_t as_int() const;     // int or bool (a float with an integral value too)
  double as_double() const;        // bool, int, float, one-element tensor/ndarray
  const std::string& as_string() const;
  const std::string& as_bytes() const;
  const std::vector<Value>& items() const;  // list or tuple
  const Dict& dict() const;
  Dict& dict();
  const Tensor& tensor() const;   // torch tensor only
  const Tensor& array() const;    // torch tensor or numpy array
  // array() checked against an expected shape; -1 matches any extent.
  const Tensor& array(std::initializer_list<std::int64_t> expected_shape) const;

  // Dict lookup: at() throws ConfigError naming the missing key and its parent path.
  const Value& at(std::string_view key) const;
  const Value* find(std::string_view key) const;
  bool contains(std::string_view key) const { return find(key) != nullptr; }
  // List/tuple element.
  const Value& at(std::size_t index) const;
  std::size_t size() const;  // elements of a list/tuple/dict

  // Numbers in a list/tuple, a 1-D (or any) tensor/ndarray: flattened, converted.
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

// Reads one torch.save zip archive (any prefix directory). Throws rasr::FormatError naming the
// file for a missing file, a non-zip or truncated archive, a missing data.pkl or storage record,
// big-endian data, and any pickle content outside the supported set.
Value load_torch_checkpoint(const std::filesystem::path& path);

// Lower level: runs a checkpoint pickle. `storage` returns the bytes of storage record <key>
// (data/<key> in the archive). `origin` names the source in error messages.
using StorageLoader =
    std::function<std::shared_ptr<const std::vector<unsigned char>>(const std::string& key)>;
Value parse_torch_pickle(std::string_view pickle, const StorageLoader& storage,
                         const std::string& origin);

// Flattens every tensor/ndarray below `root` into ("a/b/c", tensor) pairs in tree order; a
// state-dict listing for comparisons and reports.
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

#pragma once
// Writing PyTorch `torch.save`-compatible checkpoints without Python or LibTorch: a store-only
// zip archive <name>/data.pkl + <name>/data/<n> + <name>/version, where data.pkl is a protocol-2
// pickle of a dict and each tensor is rebuilt by torch._utils._rebuild_tensor_v2 from a
// persistent-id storage record (raw little-endian float32). torch.load() and
// rasr::formats::load_torch_checkpoint() both read it. (LibTorch's torch::save writes a TorchScript
// archive instead, which torch.load does not return as a dict.)
//
//   using rasr::formats::CheckpointValue;
//   CheckpointValue state = CheckpointValue::ordered_dict();
//   state.set("proj.weight", CheckpointValue::tensor({256, 422}, weights));
//   CheckpointValue root = CheckpointValue::dict();
//   root.set("model_state_dict", state);
//   root.set("feature_names", CheckpointValue::strings(names));
//   rasr::formats::save_torch_checkpoint("head.pt", root);
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace rasr::formats {

class CheckpointValue {
 public:
  enum class Kind { none, boolean, integer, floating, string, list, dict, ordered_dict, tensor, ndarray };

  CheckpointValue() = default;  // None
  static CheckpointValue boolean(bool v);
  static CheckpointValue integer(std::int64_t v);
  static CheckpointValue floating(double v);
  static CheckpointValue string(std::string v);
  static CheckpointValue list(std::vector<CheckpointValue> items = {});
  static CheckpointValue strings(const std::vector<std::string>& items);
  static CheckpointValue floats(const std::vector<double>& items);  // a list of Python floats
  static CheckpointValue dict();          // Python dict (insertion order kept)
  static CheckpointValue ordered_dict();  // collections.OrderedDict (state dicts)
  // A float32 torch tensor, C order; data.size() must equal the product of shape.
  static CheckpointValue tensor(std::vector<std::int64_t> shape, std::vector<float> data);
  // A float64 numpy array (as numpy pickles it), C order.
  static CheckpointValue ndarray(std::vector<std::int64_t> shape, std::vector<double> data);

  Kind kind() const noexcept { return kind_; }
  // Dict entries (dict / ordered_dict); a repeated key replaces the value in place.
  CheckpointValue& set(const std::string& key, CheckpointValue value);
  const std::vector<std::pair<std::string, CheckpointValue>>& entries() const noexcept { return entries_; }
  const std::vector<CheckpointValue>& items() const noexcept { return items_; }
  void push_back(CheckpointValue v);

  // Scalars and arrays, for the writer.
  bool bool_value() const noexcept { return bool_; }
  std::int64_t int_value() const noexcept { return int_; }
  double float_value() const noexcept { return float_; }
  const std::string& string_value() const noexcept { return text_; }
  const std::vector<std::int64_t>& shape() const noexcept { return shape_; }
  const std::vector<float>& tensor_data() const noexcept { return *tensor_; }
  const std::vector<double>& ndarray_data() const noexcept { return *ndarray_; }

 private:
  Kind kind_ = Kind::none;
  bool bool_ = false;
  std::int64_t int_ = 0;
  double float_ = 0;
  std::string text_;
  std::vector<CheckpointValue> items_;
  std::vector<std::pair<std::string, CheckpointValue>> entries_;
  std::vector<std::int64_t> shape_;
  std::shared_ptr<const std::vector<float>> tensor_;
  std::shared_ptr<const std::vector<double>> ndarray_;
};

// The pickle stream (protocol 2) of `root`; tensors are numbered 0, 1, ... in tree order and
// their raw bytes appended to `storages` (one entry per tensor).
std::string pickle_checkpoint(const CheckpointValue& root, std::vector<std::string>& storages);

// Writes `root` as a torch.save archive at `path` (atomically: temp name + rename). The archive's
// record prefix is `archive_name` (default: the file's stem, as torch.save names it).
void save_torch_checkpoint(const std::filesystem::path& path, const CheckpointValue& root,
                           const std::string& archive_name = "");

}  // namespace rasr::formats

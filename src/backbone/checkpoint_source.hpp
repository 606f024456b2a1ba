#pragma once
// Internal to rasr::backbone: where weights and configuration come from, independent of LibTorch.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"
#include "rasr/formats/literal.hpp"

namespace rasr::backbone::detail {

// Named float tensors of one checkpoint.
class WeightSource {
 public:
  virtual ~WeightSource() = default;
  virtual const std::string& origin() const = 0;  // the file, for messages
  virtual bool contains(const std::string& name) const = 0;
  // Throws rasr::ConfigError naming the tensor and the file when absent.
  virtual std::vector<std::int64_t> shape(const std::string& name) const = 0;
  // Copies the elements, converted to float32, C order, into `out` (shape's element count).
  virtual void read(const std::string& name, float* out) const = 0;
  // Throws rasr::FormatError naming the file when it changed since it was opened (size,
  // modification time): called once the weights are all read, so no load mixes two files.
  virtual void check_unchanged() const {}
};

struct Checkpoint {
  std::unique_ptr<WeightSource> weights;
  nlohmann::json args;        // the model's keyword arguments
  std::string config_origin;  // file (and key) the arguments came from
};

// Detects the layout (see Mast3r::load) and opens it.
Checkpoint open_checkpoint(const std::filesystem::path& path);
// The .pth layout, through the torch.save reader (rasr::formats::load_torch_checkpoint).
Checkpoint open_torch_checkpoint(const std::filesystem::path& path);

// The .pth model string and relaxed config.json readers live in rasr::formats (rasr/formats/literal.hpp).
using formats::parse_python_call;
using formats::parse_relaxed_json;

// Combines the keyword arguments (reference defaults where absent) with the sizes found in the
// weights. Throws rasr::ConfigError naming the key or tensor.
Mast3rConfig resolve_config(const nlohmann::json& args, const WeightSource& weights,
                            const std::string& config_origin);

}  // namespace rasr::backbone::detail

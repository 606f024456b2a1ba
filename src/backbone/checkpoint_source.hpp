#pragma once
// Internal to rasr::backbone: where weights and configuration come from, independent of LibTorch.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "rasr/backbone.hpp"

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
};

struct Checkpoint {
  std::unique_ptr<WeightSource> weights;
  nlohmann::json args;        // the model's keyword arguments
  std::string config_origin;  // file (and key) the arguments came from
};

// Detects the layout (see Mast3r::load) and opens it.
Checkpoint open_checkpoint(const std::filesystem::path& path);
// The .pth layout, through the torch.save reader (rasr::io::load_torch_checkpoint).
Checkpoint open_torch_checkpoint(const std::filesystem::path& path);

// Parses a Python constructor call such as "AsymmetricMASt3R(enc_depth=24, img_size=(512, 512),
// depth_mode=('exp', -inf, inf))" into {"__class__": "AsymmetricMASt3R", "enc_depth": 24, ...}.
// Literals: numbers, strings, tuples/lists (as arrays), dicts, True/False/None, inf/nan,
// float('inf'). Throws rasr::ConfigError quoting `context` and the position on a syntax error.
nlohmann::json parse_python_call(const std::string& text, const std::string& context);
// JSON that may hold Infinity, -Infinity and NaN literals (Hugging Face config.json).
nlohmann::json parse_relaxed_json(const std::string& text, const std::string& context);

// Combines the keyword arguments (reference defaults where absent) with the sizes found in the
// weights. Throws rasr::ConfigError naming the key or tensor.
Mast3rConfig resolve_config(const nlohmann::json& args, const WeightSource& weights,
                            const std::string& config_origin);

}  // namespace rasr::backbone::detail

// The original MASt3R .pth layout through the torch.save reader: {'args': Namespace(model=
// "AsymmetricMASt3R(...)"), 'model': state_dict}. No LibTorch here.
#include <cstring>

#include "checkpoint_source.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"

namespace rasr::backbone::detail {
namespace {

class TorchSource final : public WeightSource {
 public:
  TorchSource(formats::Value root, std::string origin) : root_(std::move(root)), origin_(std::move(origin)) {
    state_ = &root_.at("model");
    state_->dict();  // a dict, or a ConfigError naming the key
  }
  const std::string& origin() const override { return origin_; }
  bool contains(const std::string& name) const override {
    const formats::Value* v = state_->find(name);
    return v && v->is_array();
  }
  std::vector<std::int64_t> shape(const std::string& name) const override { return tensor(name).shape(); }
  void read(const std::string& name, float* out) const override {
    const formats::Tensor& t = tensor(name);
    if (t.dtype() == formats::DType::float32) {
      std::memcpy(out, t.data<float>(), t.nbytes());
    } else {
      const std::vector<float> values = t.to_float32();
      std::memcpy(out, values.data(), values.size() * sizeof(float));
    }
  }

 private:
  const formats::Tensor& tensor(const std::string& name) const {
    const formats::Value* v = state_->find(name);
    if (!v) throw ConfigError(origin_ + ": missing tensor '" + name + "' in 'model'");
    return v->array();
  }

  formats::Value root_;
  const formats::Value* state_ = nullptr;
  std::string origin_;
};

}  // namespace

Checkpoint open_torch_checkpoint(const std::filesystem::path& path) {
  formats::Value root = formats::load_torch_checkpoint(path);
  const formats::Value& args = root.at("args");
  // argparse.Namespace(model="AsymmetricMASt3R(...)", ...); some exports store the string itself.
  const formats::Value& model = args.is_dict() ? args.at("model") : args;
  Checkpoint ckpt;
  ckpt.config_origin = model.where();
  ckpt.args = parse_python_call(model.as_string(), ckpt.config_origin);
  ckpt.weights = std::make_unique<TorchSource>(std::move(root), path.string());
  return ckpt;
}

}  // namespace rasr::backbone::detail

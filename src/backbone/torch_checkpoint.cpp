// The original MASt3R .pth layout through the torch.save reader: {'args': Namespace(model=
// "AsymmetricMASt3R(...)"), 'model': state_dict}. No LibTorch here. The archive stays open while
// the model loads and each tensor is read from its stored record straight into the parameter's
// memory (formats::TorchArchive): no copy of the file is ever held, and the file is closed once
// the load is done.
#include <cstring>
#include <memory>

#include "checkpoint_source.hpp"
#include "rasr/error.hpp"
#include "rasr/formats/checkpoint.hpp"

namespace rasr::backbone::detail {
namespace {

class TorchSource final : public WeightSource {
 public:
  TorchSource(std::unique_ptr<formats::TorchArchive> archive, formats::Value root, std::string origin)
      : archive_(std::move(archive)), root_(std::move(root)), origin_(std::move(origin)) {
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
      archive_->read(t, out);
      return;
    }
    // Another element type: its bytes, one tensor's worth, converted and dropped.
    auto bytes = std::make_shared<std::vector<unsigned char>>(t.nbytes());
    archive_->read(t, bytes->data());
    const std::vector<float> values = formats::Tensor(t.dtype(), t.shape(), std::move(bytes)).to_float32();
    std::memcpy(out, values.data(), values.size() * sizeof(float));
  }
  void check_unchanged() const override { archive_->check_unchanged(); }

 private:
  const formats::Tensor& tensor(const std::string& name) const {
    const formats::Value* v = state_->find(name);
    if (!v) throw ConfigError(origin_ + ": missing tensor '" + name + "' in 'model'");
    return v->array();
  }

  std::unique_ptr<formats::TorchArchive> archive_;
  formats::Value root_;
  const formats::Value* state_ = nullptr;
  std::string origin_;
};

}  // namespace

Checkpoint open_torch_checkpoint(const std::filesystem::path& path) {
  auto archive = std::make_unique<formats::TorchArchive>(path);
  formats::Value root = archive->index();
  const formats::Value& args = root.at("args");
  // argparse.Namespace(model="AsymmetricMASt3R(...)", ...); some exports store the string itself.
  const formats::Value& model = args.is_dict() ? args.at("model") : args;
  Checkpoint ckpt;
  ckpt.config_origin = model.where();
  ckpt.args = parse_python_call(model.as_string(), ckpt.config_origin);
  ckpt.weights = std::make_unique<TorchSource>(std::move(archive), std::move(root), path.string());
  return ckpt;
}

}  // namespace rasr::backbone::detail

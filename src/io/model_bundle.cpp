#include "rasr/io/model_bundle.hpp"

#include <string>
#include <system_error>

#include "rasr/error.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/paths.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

namespace {

void require_file(const fs::path& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw ConfigError(what + " not found: " + path.string());
}

}  // namespace

std::optional<fs::path> find_backbone(const fs::path& dir) {
  for (const fs::path& d : {dir, dir / "mast3r"}) {
    std::error_code ec;
    if (!fs::is_directory(d, ec)) continue;
    if (fs::exists(d / "model.safetensors") && fs::exists(d / "config.json")) return d;
    std::vector<fs::path> pth;
    for (const auto& e : fs::directory_iterator(d, ec)) {
      if (e.is_regular_file() && e.path().extension() == ".pth") pth.push_back(e.path());
    }
    if (pth.size() == 1) return pth.front();
  }
  return std::nullopt;
}

ModelBundle resolve_model_bundle(ModelBundle c, bool need_backbone) {
  const bool explicit_dir = !c.models_dir.empty();
  std::error_code ec;
  if (explicit_dir && !fs::is_directory(c.models_dir, ec)) {
    throw ConfigError("models directory not found: " + c.models_dir.string());
  }
  // The bundled release folder is looked up only for what is still missing: with every path
  // given, no models folder is consulted (an install tree moved elsewhere still runs).
  auto defaults_dir = [&]() -> const fs::path& {
    if (c.models_dir.empty()) c.models_dir = release_dir();
    return c.models_dir;
  };
  auto from_dir_or_release = [&](fs::path& p, const char* file) {
    if (!p.empty()) return;
    if (explicit_dir && fs::exists(c.models_dir / file, ec)) p = c.models_dir / file;
    else p = release_dir() / file;
  };
  from_dir_or_release(c.calibration, "lastmeter_config.json");
  from_dir_or_release(c.heading_transform, "heading_transform.json");
  require_file(c.calibration, "calibration config");
  require_file(c.heading_transform, "heading transform");
  // The heading estimator is the configuration's choice (heading_model), never a file's presence.
  if (!c.heading_model.empty()) require_file(c.heading_model, "heading model");
  if (c.heads.empty()) c.heads = resolve_head_files(defaults_dir());
  for (const auto& h : c.heads) require_file(h, "head checkpoint");
  if (!need_backbone) {
    // the caller supplies the model
  } else if (c.backbone.empty()) {
    if (auto found = find_backbone(defaults_dir())) {
      c.backbone = *found;
    } else {
      throw ConfigError("no backbone checkpoint: none given and none found in " + c.models_dir.string() +
                        " (model.safetensors + config.json, or one *.pth); pass the backbone (rasr-run, "
                        "rasr-pairuav --backbone; NavigatorConfig::backbone), e.g. "
                        "MASt3R_ViTLarge_BaseDecoder_512_catmlpdpt_metric.pth");
    }
  }
  if (need_backbone) require_file(c.backbone, "backbone checkpoint");
  return c;
}

}  // namespace rasr::io

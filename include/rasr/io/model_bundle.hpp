#pragma once
// The model files a run needs, and how a partly given set is completed: rasr::Navigator and the
// split job (rasr-pairuav) both resolve their models here, so they find the same files.
#include <filesystem>
#include <optional>
#include <vector>

namespace rasr::io {

struct ModelBundle {
  // Folder searched for what is not given explicitly: head checkpoints (distance_head_*.pt,
  // else *.pt), lastmeter_config.json, heading_transform.json and a backbone
  // (model.safetensors + config.json, or a single *.pth under it or its mast3r/ subfolder).
  // Empty: the bundled release folder, looked up only when something is not given (every path
  // given: no models folder is consulted). The heading model is never found here: set it.
  std::filesystem::path models_dir;
  std::filesystem::path backbone;            // MASt3R: .pth, .safetensors or a HF folder
  std::vector<std::filesystem::path> heads;  // in the calibration's head order (a, b, c, d)
  std::filesystem::path calibration;         // lastmeter_config.json
  std::filesystem::path heading_transform;   // heading_transform.json
  std::filesystem::path heading_model;       // ridge sin/cos JSON; empty: geometric heading
};

// Every default resolved to a concrete path, every file checked to exist (the backbone only with
// `need_backbone`). Throws rasr::ConfigError naming the missing file or folder.
ModelBundle resolve_model_bundle(ModelBundle bundle, bool need_backbone = true);

// A MASt3R checkpoint under `dir`: model.safetensors (+ config.json), else the only *.pth, in
// dir or dir/mast3r.
std::optional<std::filesystem::path> find_backbone(const std::filesystem::path& dir);

}  // namespace rasr::io

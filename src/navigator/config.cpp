#include "rasr/navigator/navigator.hpp"

#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/model_bundle.hpp"

namespace rasr {
namespace fs = std::filesystem;

std::vector<std::pair<std::string, double>> StageTimings::stages() const {
  return {{"load_images", load_images}, {"preprocess", preprocess}, {"backbone", backbone},
          {"descriptor", descriptor},   {"heads", heads},           {"heading", heading},
          {"calibration", calibration}};
}

// Every default resolved to a concrete path, every file checked to exist.
NavigatorConfig resolve_navigator_config(NavigatorConfig c, bool need_backbone) {
  static_cast<io::ModelBundle&>(c) = io::resolve_model_bundle(std::move(c), need_backbone);
  if (c.image_size < 16) throw ConfigError("image_size must be >= 16, got " + std::to_string(c.image_size));
  return c;
}

}  // namespace rasr

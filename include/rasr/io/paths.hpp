#pragma once
// Where the bundled model artifacts (released RASR configs and heads) are found.
#include <filesystem>

namespace rasr::io {

// The directory holding the bundled artifacts, e.g. <dir>/rasr-pairuav-2026/lastmeter_config.json.
// Looked up in order: $RASR_MODELS_DIR, <executable>/../share/rasr/models (build and install
// trees both have this layout), then the install prefix compiled in. Throws rasr::ConfigError
// naming every place tried when none exists.
std::filesystem::path models_dir();

// models_dir() / "rasr-pairuav-2026": the released RASR artifacts.
std::filesystem::path release_dir();

}  // namespace rasr::io

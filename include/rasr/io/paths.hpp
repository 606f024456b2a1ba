#pragma once
// Where the bundled model artifacts (released RASR configs and heads) are found.
#include <filesystem>

#include "rasr/export.hpp"

namespace rasr::io {

// The directory holding the bundled artifacts, e.g. <dir>/rasr-pairuav-2026/lastmeter_config.json.
// Looked up in order: $RASR_MODELS_DIR; the models of the installed rasr package the program was
// compiled against (see below); <executable>/../share/rasr/models (the build tree and installed
// tools); the install prefix compiled in. Throws rasr::ConfigError naming every place tried when
// none exists.
RASR_API std::filesystem::path models_dir();

// models_dir() / "rasr-pairuav-2026": the released RASR artifacts.
RASR_API std::filesystem::path release_dir();

// Adds `dir` to the places models_dir() looks (after $RASR_MODELS_DIR). Returns true.
RASR_API bool register_package_models_dir(const char* dir);

}  // namespace rasr::io

// An installed rasr is relocatable: its exported rasr::io target defines RASR_PACKAGE_MODELS_DIR
// as <the prefix find_package found it in>/share/rasr/models for the code that uses it, and each
// such translation unit records that directory at start-up. This works with the static
// libraries, whose code runs from the consumer's executable, far from rasr's prefix, and with the
// shared librasr_navigator.so, which exports these three (rasr/export.hpp).
#ifdef RASR_PACKAGE_MODELS_DIR
namespace {
[[maybe_unused]] const bool rasr_package_models_dir_registered =
    ::rasr::io::register_package_models_dir(RASR_PACKAGE_MODELS_DIR);
}  // namespace
#endif

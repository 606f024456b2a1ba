#include "rasr/io/paths.hpp"

#include <cstdlib>
#include <string>
#include <system_error>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

fs::path models_dir() {
  std::vector<fs::path> tried;
  if (const char* env = std::getenv("RASR_MODELS_DIR"); env && *env) {
    tried.emplace_back(env);
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path().parent_path() / "share" / "rasr" / "models");
  tried.emplace_back(RASR_INSTALLED_MODELS_DIR);
  for (const auto& dir : tried) {
    if (fs::is_directory(dir, ec)) return dir;
  }
  std::string msg = "rasr: bundled models directory not found; tried:";
  for (const auto& dir : tried) msg += " " + dir.string();
  throw ConfigError(msg + " (set RASR_MODELS_DIR)");
}

fs::path release_dir() { return models_dir() / "rasr-pairuav-2026"; }

}  // namespace rasr::io

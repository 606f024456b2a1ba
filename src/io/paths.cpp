#include "rasr/io/paths.hpp"

#include <cstdlib>
#include <mutex>
#include <string>
#include <system_error>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
namespace {
struct PackageDirs {
  std::mutex mutex;
  std::vector<fs::path> dirs;
};
// Constructed on first use: registrations run during other translation units' static start-up.
PackageDirs& package_dirs() {
  static PackageDirs instance;
  return instance;
}
}  // namespace

bool register_package_models_dir(const char* dir) {
  if (!dir || !*dir) return true;
  PackageDirs& p = package_dirs();
  std::lock_guard<std::mutex> lock(p.mutex);
  const fs::path path(dir);
  for (const auto& known : p.dirs) {
    if (known == path) return true;
  }
  p.dirs.push_back(path);
  return true;
}

fs::path models_dir() {
  std::vector<fs::path> tried;
  if (const char* env = std::getenv("RASR_MODELS_DIR"); env && *env) {
    tried.emplace_back(env);
  }
  {
    PackageDirs& p = package_dirs();
    std::lock_guard<std::mutex> lock(p.mutex);
    tried.insert(tried.end(), p.dirs.begin(), p.dirs.end());
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path().parent_path() / "share" / "rasr" / "models");
  tried.emplace_back(RASR_INSTALLED_MODELS_DIR);
  for (const auto& dir : tried) {
    if (fs::is_directory(dir, ec)) return dir;
  }
  std::string msg = "bundled models directory not found; tried:";
  for (const auto& dir : tried) msg += " " + dir.string();
  throw ConfigError(msg + " (set RASR_MODELS_DIR)");
}

fs::path release_dir() { return models_dir() / "rasr-pairuav-2026"; }

}  // namespace rasr::io

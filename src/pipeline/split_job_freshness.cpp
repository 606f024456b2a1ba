// Whether a stage of the split job may be skipped: Make's rule on its files, and the settings
// an earlier run recorded in summary.json.
#include "split_job_freshness.hpp"

#include <algorithm>
#include <system_error>

#include "rasr/error.hpp"

namespace rasr::pipeline::detail {
namespace fs = std::filesystem;

bool file_exists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

// Make's rule: every output exists and none is older than any input.
bool up_to_date(const std::vector<fs::path>& outputs, const std::vector<fs::path>& inputs) {
  std::error_code ec;
  fs::file_time_type oldest_output = fs::file_time_type::max();
  for (const auto& o : outputs) {
    const auto t = fs::last_write_time(o, ec);
    if (ec) return false;
    oldest_output = std::min(oldest_output, t);
  }
  for (const auto& i : inputs) {
    const auto t = fs::last_write_time(i, ec);
    if (!ec && t > oldest_output) return false;
  }
  return true;
}

void require_input(const fs::path& p, const std::string& how) {
  if (!file_exists(p)) throw InputError(p.string() + " not found: " + how);
}

// The settings an earlier run recorded for `stage`; empty when none.
std::vector<std::string> previous_settings(const nlohmann::json& previous, const std::string& stage) {
  const auto st = previous.find("stages");
  if (st == previous.end() || !st->is_object() || !st->contains(stage)) return {};
  const auto& s = (*st)[stage];
  if (!s.contains("settings") || !s["settings"].is_array()) return {};
  std::vector<std::string> out;
  for (const auto& v : s["settings"]) {
    if (v.is_string()) out.push_back(v.get<std::string>());
  }
  return out;
}

std::string absolute_text(const fs::path& p) {
  std::error_code ec;
  const fs::path a = fs::absolute(p, ec);
  return (ec ? p : a).lexically_normal().string();
}

}  // namespace rasr::pipeline::detail

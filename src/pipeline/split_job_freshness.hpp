#pragma once
// Freshness of the split job's stages (split_job_freshness.cpp); internal to rasr::pipeline.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace rasr::pipeline::detail {

bool file_exists(const std::filesystem::path& p);
// Make's rule: every output exists and none is older than any input.
bool up_to_date(const std::vector<std::filesystem::path>& outputs, const std::vector<std::filesystem::path>& inputs);
// Throws rasr::InputError naming `p` and `how` to make it when it does not exist.
void require_input(const std::filesystem::path& p, const std::string& how);
// The settings an earlier run recorded for `stage`; empty when none.
std::vector<std::string> previous_settings(const nlohmann::json& previous, const std::string& stage);
// `p` absolute and normalised (as given when that fails): how settings name files.
std::string absolute_text(const std::filesystem::path& p);

}  // namespace rasr::pipeline::detail

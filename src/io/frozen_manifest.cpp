#include "rasr/io/frozen_manifest.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <tuple>
#include <utility>
#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/formats/sha256.hpp"
#include "rasr/io/csv.hpp"

namespace rasr::io {

VerifyCheck verify_check(bool ok, std::string line) { return {ok, fmt::format("{:<4}  {}", ok ? "ok" : "FAIL", line)}; }
namespace fs = std::filesystem;
namespace {

std::string file_name(const std::string& path) { return fs::path(path).filename().string(); }


VerifyCheck failed(const std::string& name, const fs::path& path, const std::string& what) {
  return verify_check(false, fmt::format("{} ({}): {}", name, path.string(), what));
}

// Checks in order of cost, each only when the cheaper ones passed: a file of the wrong size is
// not hashed (it may be huge, or still growing), a file of the wrong digest not parsed.
VerifyCheck check_file(const FrozenManifest::File& entry, const fs::path& path) {
  const std::string name = file_name(entry.path);
  std::error_code ec;
  if (!fs::exists(path, ec)) return verify_check(false, fmt::format("{}: missing file {}", name, path.string()));
  try {
    const std::uint64_t bytes = formats::require_regular_file(path);
    if (bytes != entry.bytes) {
      return failed(name, path, bytes == 0 ? fmt::format("empty file, expected {} bytes", entry.bytes)
                                           : fmt::format("{} bytes, expected {} (not hashed)", bytes, entry.bytes));
    }
    const std::string sha = formats::sha256_file(path);
    if (sha != entry.sha256) return failed(name, path, fmt::format("sha256 {}, expected {}", sha, entry.sha256));
    if (!entry.required_columns.empty()) {
      const CsvReader csv(path);
      std::vector<std::string> missing;
      for (const std::string& c : entry.required_columns) {
        if (!csv.column(c)) missing.push_back(c);
      }
      if (!missing.empty()) {
        return failed(name, path, "no column " + formats::capped_list(missing, missing.size()));
      }
    }
    return verify_check(true, fmt::format("{}: {} bytes, sha256 {}", name, bytes, sha));
  } catch (const Error& e) {
    // Unreadable, not a regular file, a header that cannot be read: a failed check like the others.
    return verify_check(false, fmt::format("{}: {}", name, e.what()));
  }
}

}  // namespace

FrozenManifest read_frozen_manifest(const fs::path& path) {
  const nlohmann::json j =
      formats::parse_json<InputError>(formats::read_input_file(path, formats::kMaxJsonBytes), path.string());
  if (!j.is_object()) throw InputError(path.string() + ": not a JSON object");
  auto bad = [&](const std::string& key, const char* what) {
    return InputError(fmt::format("{}: key \"{}\" missing or not {}", path.string(), key, what));
  };
  auto text = [&](const nlohmann::json& o, const std::string& key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end() || !it->is_string()) throw bad(where + key, "a string");
    return it->get<std::string>();
  };
  auto digest = [&](const nlohmann::json& o, const std::string& key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end() || !it->is_string() || !formats::is_sha256_hex(it->get<std::string>())) {
      throw bad(where + key, "a SHA-256 (64 lower-case hex digits)");
    }
    return it->get<std::string>();
  };
  auto count = [&](const nlohmann::json& o, const std::string& key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end() || !it->is_number_unsigned()) throw bad(where + key, "a non-negative whole number");
    return it->get<std::uint64_t>();
  };
  FrozenManifest m;
  if (j.contains("name")) m.name = text(j, "name", "");
  if (j.contains("expected_result_txt_sha256")) m.result_txt_sha256 = digest(j, "expected_result_txt_sha256", "");
  if (j.contains("expected_submit_zip_sha256")) m.result_zip_sha256 = digest(j, "expected_submit_zip_sha256", "");
  if (j.contains("expected_rows")) m.rows = count(j, "expected_rows", "");
  if (j.contains("expected_selfpair_zeroed_rows")) m.self_pairs = count(j, "expected_selfpair_zeroed_rows", "");
  const auto files = j.find("files");
  if (files == j.end() || !files->is_array() || files->empty()) throw bad("files", "a non-empty list");
  for (std::size_t i = 0; i < files->size(); ++i) {
    const auto& f = (*files)[i];
    const std::string where = fmt::format("files[{}].", i);
    if (!f.is_object()) throw bad(where.substr(0, where.size() - 1), "an object");
    FrozenManifest::File file;
    file.path = text(f, "path", where);
    if (file_name(file.path).empty()) throw bad(where + "path", "a path naming a file");
    file.bytes = count(f, "bytes", where);
    file.sha256 = digest(f, "sha256", where);
    if (const auto columns = f.find("required_columns"); columns != f.end()) {
      if (!columns->is_array()) throw bad(where + "required_columns", "a list");
      for (const auto& c : *columns) {
        if (!c.is_string()) throw bad(where + "required_columns", "a list of strings");
        file.required_columns.push_back(c.get<std::string>());
      }
    }
    for (std::size_t k = 0; k < m.files.size(); ++k) {
      if (file_name(m.files[k].path) == file_name(file.path)) {
        throw InputError(fmt::format("{}: files[{}] and files[{}] both name {}: inputs are matched by file name",
                                     path.string(), k, i, file_name(file.path)));
      }
    }
    m.files.push_back(std::move(file));
  }
  return m;
}

bool verify_inputs(const FrozenManifest& manifest, const std::vector<fs::path>& inputs, const CheckSink& sink) {
  bool all = true;
  auto emit = [&](const VerifyCheck& c) {
    all = all && c.ok;
    sink(c);
  };
  std::vector<bool> listed(inputs.size(), false);
  for (const auto& entry : manifest.files) {
    const std::string name = file_name(entry.path);
    std::vector<std::size_t> matches;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      if (inputs[i].filename() == name) {
        matches.push_back(i);
        listed[i] = true;
      }
    }
    if (matches.empty()) {
      emit(verify_check(false, fmt::format("{}: missing file (no input of that name)", name)));
    } else if (matches.size() > 1) {
      std::vector<std::string> paths;
      for (std::size_t i : matches) paths.push_back(inputs[i].string());
      emit(verify_check(false, fmt::format("{}: {} inputs of that name ({}): which one is the artifact is ambiguous", name,
                                    matches.size(), formats::capped_list(paths, paths.size()))));
    } else {
      emit(check_file(entry, inputs[matches.front()]));
    }
  }
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (!listed[i]) emit(verify_check(false, fmt::format("{}: an input the manifest does not list", inputs[i].string())));
  }
  return all;
}

}  // namespace rasr::io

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
namespace fs = std::filesystem;
namespace {

std::string file_name(const std::string& path) { return fs::path(path).filename().string(); }

VerifyCheck check(bool ok, std::string line) { return {ok, fmt::format("{:<4}  {}", ok ? "ok" : "FAIL", line)}; }

VerifyCheck failed(const std::string& name, const fs::path& path, const std::string& what) {
  return check(false, fmt::format("{} ({}): {}", name, path.string(), what));
}

// Checks in order of cost, each only when the cheaper ones passed: a file of the wrong size is
// not hashed (it may be huge, or still growing), a file of the wrong digest not parsed.
VerifyCheck check_file(const FrozenManifest::File& entry, const fs::path& path) {
  const std::string name = file_name(entry.path);
  std::error_code ec;
  if (!fs::exists(path, ec)) return check(false, fmt::format("{}: missing file {}", name, path.string()));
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
    return check(true, fmt::format("{}: {} bytes, sha256 {}", name, bytes, sha));
  } catch (const Error& e) {
    // Unreadable, not a regular file, a header that cannot be read: a failed check like the others.
    return check(false, fmt::format("{}: {}", name, e.what()));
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
      emit(check(false, fmt::format("{}: missing file (no input of that name)", name)));
    } else if (matches.size() > 1) {
      std::vector<std::string> paths;
      for (std::size_t i : matches) paths.push_back(inputs[i].string());
      emit(check(false, fmt::format("{}: {} inputs of that name ({}): which one is the artifact is ambiguous", name,
                                    matches.size(), formats::capped_list(paths, paths.size()))));
    } else {
      emit(check_file(entry, inputs[matches.front()]));
    }
  }
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    if (!listed[i]) emit(check(false, fmt::format("{}: an input the manifest does not list", inputs[i].string())));
  }
  return all;
}

bool verify_outputs(const FrozenManifest& manifest, const CalibrateFilesReport& report, const CheckSink& sink) {
  bool all = true;
  auto emit = [&](bool ok, const std::string& line) {
    all = all && ok;
    sink(check(ok, line));
  };
  for (const auto& [path, expected] : {std::pair{report.result_txt, manifest.result_txt_sha256},
                                       std::pair{report.result_zip, manifest.result_zip_sha256}}) {
    if (expected.empty()) continue;
    const std::string sha = formats::sha256_file(path);
    emit(sha == expected, fmt::format("{}: sha256 {}{}", path.filename().string(), sha,
                                      sha == expected ? "" : ", expected " + expected));
  }
  for (const auto& [what, got, expected] : {std::tuple{"rows", report.rows, manifest.rows},
                                            std::tuple{"self-pairs", report.self_pairs, manifest.self_pairs}}) {
    if (!expected) continue;
    emit(got == *expected,
         fmt::format("{}: {}{}", what, got, got == *expected ? "" : fmt::format(", expected {}", *expected)));
  }
  return all;
}

bool calibrate_verified(const Calibration& calibration, CalibrateFilesOptions options, const FrozenManifest& manifest,
                        const CheckSink& sink) {
  std::vector<fs::path> inputs = options.head_csvs;
  inputs.push_back(options.heading_csv);
  if (!verify_inputs(manifest, inputs, sink)) return false;
  // The manifest's counts are checks of their own, reported as lines.
  options.expected_rows.reset();
  options.expected_self_pairs.reset();
  options.official_counts = false;
  options.write_zip = true;
  // The outputs are written to a folder of their own inside --out (one file system, so the
  // renames below are atomic) and appear in --out only once every check passed: a result that
  // failed verification is never left where a verified one is expected.
  const fs::path out_dir = options.out_dir;
  const fs::path staging = out_dir / fmt::format(".rasr-verify-{}", ::getpid());
  std::error_code ec;
  fs::remove_all(staging, ec);
  options.out_dir = staging;
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code e;
      fs::remove_all(dir, e);
    }
  } cleanup{staging};
  CalibrateFilesReport report;
  try {
    report = calibrate_files(calibration, options);
  } catch (const InputError& e) {
    sink(check(false, fmt::format("calibration: {}", e.what())));
    return false;
  }
  if (!verify_outputs(manifest, report, sink)) return false;
  for (fs::path* file : {&report.distance_csv, &report.heading_csv, &report.result_txt, &report.result_zip}) {
    const fs::path target = out_dir / file->filename();
    fs::rename(*file, target, ec);
    if (ec) throw IoError(target, ec.value(), "cannot rename the verified output into place");
    *file = target;
  }
  formats::sync_directory(out_dir);
  return true;
}

VerifyOutcome calibrate_verified(const Calibration& calibration, const CalibrateFilesOptions& options,
                                 const fs::path& manifest_path, const CheckSink& sink) {
  VerifyOutcome outcome;
  FrozenManifest manifest;
  try {
    manifest = read_frozen_manifest(manifest_path);
  } catch (const Error& e) {
    // A malformed manifest proves nothing: a failed check, named like the others.
    sink(check(false, e.what()));
    return outcome;
  }
  outcome.manifest_name = manifest.name;
  outcome.reproduced = calibrate_verified(calibration, options, manifest, sink);
  return outcome;
}

}  // namespace rasr::io

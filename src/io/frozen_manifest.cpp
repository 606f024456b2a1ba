#include "rasr/io/frozen_manifest.hpp"

#include <fmt/format.h>

#include <fstream>
#include <tuple>
#include <utility>
#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/sha256.hpp"
#include "rasr/io/csv.hpp"

namespace rasr::io {
namespace fs = std::filesystem;
namespace {

std::string file_name(const std::string& path) { return fs::path(path).filename().string(); }

VerifyCheck check(bool ok, std::string line) { return {ok, fmt::format("{:<4}  {}", ok ? "ok" : "FAIL", line)}; }

VerifyCheck check_file(const FrozenManifest::File& entry, const fs::path& path) {
  const std::string name = file_name(entry.path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return check(false, fmt::format("{}: missing file {}", name, path.string()));
  const std::uint64_t bytes = fs::file_size(path, ec);
  const std::string sha = formats::sha256_file(path);
  std::vector<std::string> problems;
  if (bytes != entry.bytes) problems.push_back(fmt::format("{} bytes, expected {}", bytes, entry.bytes));
  if (sha != entry.sha256) problems.push_back(fmt::format("sha256 {}, expected {}", sha, entry.sha256));
  if (!entry.required_columns.empty()) {
    const CsvReader csv(path);
    for (const std::string& c : entry.required_columns) {
      if (!csv.column(c)) problems.push_back("no column " + c);
    }
  }
  if (problems.empty()) return check(true, fmt::format("{}: {} bytes, sha256 {}", name, bytes, sha));
  std::string text;
  for (const auto& p : problems) text += (text.empty() ? "" : "; ") + p;
  return check(false, fmt::format("{} ({}): {}", name, path.string(), text));
}

}  // namespace

FrozenManifest read_frozen_manifest(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open the manifest");
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_object()) throw InputError(path.string() + ": not a JSON object");
  auto bad = [&](const std::string& key, const char* what) {
    return InputError(fmt::format("{}: key \"{}\" missing or not {}", path.string(), key, what));
  };
  auto text = [&](const nlohmann::json& o, const std::string& key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end() || !it->is_string()) throw bad(where + key, "a string");
    return it->get<std::string>();
  };
  auto count = [&](const nlohmann::json& o, const std::string& key, const std::string& where) {
    const auto it = o.find(key);
    if (it == o.end() || !it->is_number_unsigned()) throw bad(where + key, "a non-negative whole number");
    return it->get<std::uint64_t>();
  };
  FrozenManifest m;
  m.name = j.value("name", std::string());
  if (j.contains("expected_result_txt_sha256")) m.result_txt_sha256 = text(j, "expected_result_txt_sha256", "");
  if (j.contains("expected_submit_zip_sha256")) m.result_zip_sha256 = text(j, "expected_submit_zip_sha256", "");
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
    file.bytes = count(f, "bytes", where);
    file.sha256 = text(f, "sha256", where);
    if (f.contains("required_columns")) {
      if (!f["required_columns"].is_array()) throw bad(where + "required_columns", "a list");
      for (const auto& c : f["required_columns"]) {
        if (!c.is_string()) throw bad(where + "required_columns", "a list of strings");
        file.required_columns.push_back(c.get<std::string>());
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
    std::optional<std::size_t> match;
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      if (inputs[i].filename() == name) {
        match = i;
        listed[i] = true;
      }
    }
    if (match) emit(check_file(entry, inputs[*match]));
    else emit(check(false, fmt::format("{}: missing file (no input of that name)", name)));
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
  const CalibrateFilesReport report = calibrate_files(calibration, options);
  return verify_outputs(manifest, report, sink);
}

}  // namespace rasr::io

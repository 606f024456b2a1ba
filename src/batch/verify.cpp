#include "rasr/batch/verify.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <system_error>
#include <tuple>
#include <utility>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"  // sync_directory
#include "rasr/formats/sha256.hpp"

namespace rasr::batch {
namespace fs = std::filesystem;
using namespace rasr::io;  // moved from io: the manifest and its checks are io's

bool verify_outputs(const FrozenManifest& manifest, const CalibrateFilesReport& report, const CheckSink& sink) {
  bool all = true;
  auto emit = [&](bool ok, const std::string& line) {
    all = all && ok;
    sink(verify_check(ok, line));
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
    sink(verify_check(false, fmt::format("calibration: {}", e.what())));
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
    sink(verify_check(false, e.what()));
    return outcome;
  }
  outcome.manifest_name = manifest.name;
  outcome.reproduced = calibrate_verified(calibration, options, manifest, sink);
  return outcome;
}

}  // namespace rasr::batch

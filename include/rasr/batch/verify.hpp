#pragma once
// rasr-calibrate --verify: the frozen artifact manifest's checks (rasr/io/frozen_manifest.hpp)
// around a calibration run, so that a result appears only once it is proven to reproduce the
// release's.
#include <filesystem>
#include <string>

#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/frozen_manifest.hpp"

namespace rasr::batch {

// The outputs of calibrate_files against the manifest: result.txt and result.zip SHA-256, rows,
// self-pairs (each that the manifest states). Returns whether all passed.
bool verify_outputs(const io::FrozenManifest& manifest, const CalibrateFilesReport& report, const io::CheckSink& sink);

// The whole --verify run: inputs checked, calibrated (with the manifest's counts checked as
// checks, not by calibrate_files) only when they all passed, outputs checked. Returns whether
// every check passed: the official submission (or the manifest's) was reproduced. The outputs
// are written beside options.out_dir first and moved into it only then: after a failed
// verification --out holds no new result (what was there before is left as it was). Input errors
// of the calibration itself are a failed check; an output that cannot be written throws.
bool calibrate_verified(const Calibration& calibration, CalibrateFilesOptions options, const io::FrozenManifest& manifest,
                        const io::CheckSink& sink);

struct VerifyOutcome {
  bool reproduced = false;
  std::string manifest_name;  // the manifest's "name", when it could be read
};
// As above with the manifest read from `manifest_path`: a manifest that cannot be read or is
// malformed is one FAIL line naming the file and the key, and nothing is calibrated.
VerifyOutcome calibrate_verified(const Calibration& calibration, const CalibrateFilesOptions& options,
                                 const std::filesystem::path& manifest_path, const io::CheckSink& sink);

}  // namespace rasr::batch

#pragma once
// Proof of a reproduced submission: the release's frozen_artifacts_manifest.json (shipped in
// models/rasr-pairuav-2026/) lists the size and SHA-256 of the five frozen prediction CSVs and
// the SHA-256 of the result.txt and submit.zip they must give, with the row and self-pair counts:
//   {"expected_submit_zip_sha256": ..., "expected_result_txt_sha256": ..., "expected_rows": N,
//    "expected_selfpair_zeroed_rows": M,
//    "files": [{"path": "distance_head_a.csv", "bytes": B, "sha256": ..., "required_columns": [...]}, ...]}
// What rasr-calibrate --verify checks (rasr/batch/verify.hpp runs it): every input is matched to its manifest entry by file name
// (as the release's verify script finds them under its artifact root), checked before
// calibrating (size, SHA-256, required columns), and the outputs after (result.txt and
// result.zip SHA-256, rows, self-pairs).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace rasr::io {

struct FrozenManifest {
  struct File {
    std::string path;  // a file name (matched by its last component)
    std::uint64_t bytes = 0;
    std::string sha256;
    std::vector<std::string> required_columns;
  };
  std::string name;
  std::vector<File> files;
  std::string result_txt_sha256, result_zip_sha256;
  std::optional<std::size_t> rows, self_pairs;
};

// Throws rasr::InputError naming the file and the key that is missing or of the wrong type (a
// digest that is not 64 lower-case hex digits, two entries of one file name), or the nesting or
// size limit it breaks (rasr/formats/limits.hpp).
FrozenManifest read_frozen_manifest(const std::filesystem::path& path);

// One check: "ok" or "FAIL", what was checked, and what was found.
struct VerifyCheck {
  bool ok = false;
  std::string line;
};
using CheckSink = std::function<void(const VerifyCheck&)>;
// A check's line: "ok  " or "FAIL", two spaces, `line`.
VerifyCheck verify_check(bool ok, std::string line);

// The inputs against the manifest: one check per manifest entry (a missing, unreadable, empty or
// special file, a size or SHA-256 that differs, a missing column, an entry no input or two
// inputs match) and one per input the manifest does not list. A file of the wrong size is not
// hashed. Returns whether all passed; never throws for a bad input, which is a failed check.
bool verify_inputs(const FrozenManifest& manifest, const std::vector<std::filesystem::path>& inputs,
                   const CheckSink& sink);

}  // namespace rasr::io

// The frozen artifact manifest of rasr-calibrate --verify. A manifest that reads must give
// digests that are hex and entries of distinct file names; checking inputs against it never
// throws (every problem is a FAIL line) and fails when any entry's file is absent.
#include <filesystem>
#include <string>

#include "fuzz_common.hpp"
#include "rasr/formats/sha256.hpp"
#include "rasr/io/frozen_manifest.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = rasr::fuzz::scratch_file("manifest.json", data, size);
  rasr::io::FrozenManifest manifest;
  try {
    manifest = rasr::io::read_frozen_manifest(path);
  } catch (const rasr::Error&) {
    return 0;
  }
  for (const auto& f : manifest.files) {
    if (!rasr::formats::is_sha256_hex(f.sha256)) __builtin_trap();
  }
  for (const std::string* d : {&manifest.result_txt_sha256, &manifest.result_zip_sha256}) {
    if (!d->empty() && !rasr::formats::is_sha256_hex(*d)) __builtin_trap();
  }
  // One real input (a small CSV); the manifest's other entries have no input.
  static const std::string csv = "manifest_index,range_pred\n0,1.5\n";
  const auto input = rasr::fuzz::scratch_file("input.csv", reinterpret_cast<const std::uint8_t*>(csv.data()), csv.size());
  bool named = false;
  for (const auto& f : manifest.files) named = named || std::filesystem::path(f.path).filename() == "input.csv";
  std::size_t lines = 0;
  bool ok = true;
  try {
    ok = rasr::io::verify_inputs(manifest, {input}, [&](const rasr::io::VerifyCheck& c) {
      ++lines;
      if (c.line.empty()) __builtin_trap();
    });
  } catch (...) {
    __builtin_trap();  // a bad input is a FAIL line, never an exception
  }
  // One line per entry, and one for the input when no entry names it (then nothing passed).
  if (lines != manifest.files.size() + (named ? 0 : 1)) __builtin_trap();
  if (!named && ok) __builtin_trap();
  return 0;
}

// rasr-calibrate --verify and rasr::io's frozen-manifest checks, with a manifest in the release's
// frozen_artifacts_manifest.json format made for the calibration fixture: the reproduction
// passes; one changed byte in a head file, or a missing file, fails and names the file.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/frozen_manifest.hpp"
#include "rasr/io/paths.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using Catch::Contains;
using rasr_test::read;

namespace {
const fs::path kData = fs::path(RASR_TEST_DATA) / "calibration";
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";
const std::vector<std::string> kInputs = {"distance_head_a.csv", "distance_head_b.csv", "distance_head_c.csv",
                                          "distance_head_d.csv", "heading_predictions.csv"};

// rasr-calibrate --verify over the five inputs in `dir` (the heading file under `heading`);
// returns the exit status, the output in `log`.
int verify(const fs::path& dir, const fs::path& out, std::string& log, const std::string& heading = kInputs[4],
           const fs::path& manifest = kData / "frozen_artifacts_manifest.json") {
  std::string cmd = std::string(RASR_BIN_DIR) + "/rasr-calibrate --quiet --heads";
  for (std::size_t i = 0; i < 4; ++i) cmd += " " + (dir / kInputs[i]).string();
  cmd += " --heading " + (dir / heading).string() + " --out " + out.string() + " --verify " +
         manifest.string() + " > " + (out.string() + ".log") + " 2>&1";
  const int status = std::system(cmd.c_str());
  log = read(out.string() + ".log");
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A copy of the fixture's inputs, to tamper with.
fs::path copy_inputs(const fs::path& dir) {
  fs::create_directories(dir);
  for (const auto& name : kInputs) fs::copy_file(kData / name, dir / name, fs::copy_options::overwrite_existing);
  return dir;
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}
}  // namespace

TEST_CASE("frozen manifest: the release's bundled manifest reads", "[verify]") {
  const auto m = rasr::io::read_frozen_manifest(kRelease / "frozen_artifacts_manifest.json");
  REQUIRE(m.files.size() == 5);
  CHECK(m.files[0].path == "distance_head_a.csv");
  CHECK(m.files[4].path == "heading_predictions.csv");
  CHECK(m.files[4].required_columns == std::vector<std::string>{"heading_pred"});
  CHECK(m.rows == std::optional<std::size_t>(2'773'116));
  CHECK(m.self_pairs == std::optional<std::size_t>(51'354));
  CHECK(m.result_zip_sha256 == "2f742f2eff83e535b96a8dbd46db370fa3ac0538a9f3e53b684d65c253b34b77");
  // And it is installed with the models the tools find.
  CHECK(fs::exists(rasr::io::release_dir() / "frozen_artifacts_manifest.json"));

  const fs::path dir = rasr_test::scratch_dir("frozen_manifest_bad");
  rasr_test::write(dir / "m.json", R"({"files": [{"path": "a.csv", "bytes": -1, "sha256": "x"}]})");
  CHECK_THROWS_WITH(rasr::io::read_frozen_manifest(dir / "m.json"), Contains("m.json") && Contains("files[0].bytes"));
  fs::remove_all(dir);
}

TEST_CASE("rasr-calibrate --verify: the fixture's reproduction passes, check by check", "[verify]") {
  const fs::path out = rasr_test::scratch_dir("verify_pass") / "out";
  std::string log;
  CHECK(verify(kData, out, log) == 0);
  for (const auto& name : kInputs) CHECK_THAT(log, Contains("ok    " + name + ": "));
  CHECK_THAT(log, Contains("ok    result.txt: sha256 d81df3af") && Contains("ok    result.zip: sha256 b0f3c26c") &&
                      Contains("ok    rows: 20118") && Contains("ok    self-pairs: 373"));
  CHECK(count_of(log, "ok    ") == 9);
  CHECK(count_of(log, "FAIL  ") == 0);
  CHECK_THAT(log, Contains("reproduced the official submission"));
  CHECK(read(out / "result.zip") == read(kData / "expected" / "result.zip"));
  fs::remove_all(out.parent_path());
}

TEST_CASE("rasr-calibrate --verify: a changed byte in a head file fails and names it", "[verify]") {
  const fs::path work = rasr_test::scratch_dir("verify_tampered");
  const fs::path dir = copy_inputs(work / "in");
  std::string text = read(dir / "distance_head_c.csv");
  const std::size_t at = text.find("-0.") + 3;  // one digit of a prediction, same size
  text[at] = text[at] == '9' ? '8' : static_cast<char>(text[at] + 1);
  rasr_test::write(dir / "distance_head_c.csv", text);
  std::string log;
  CHECK(verify(dir, work / "out", log) == 1);
  const auto m = rasr::io::read_frozen_manifest(kData / "frozen_artifacts_manifest.json");
  CHECK_THAT(log, Contains("FAIL  distance_head_c.csv") && Contains("sha256 ") && Contains("expected " + m.files[2].sha256));
  CHECK(count_of(log, "FAIL  ") == 1);
  CHECK_THAT(log, Contains("ok    distance_head_b.csv"));
  CHECK_THAT(log, !Contains("reproduced the official submission") && Contains("NOT reproduced"));
  // Nothing is calibrated from inputs that failed their checks.
  CHECK_FALSE(fs::exists(work / "out" / "result.zip"));
  fs::remove_all(work);
}

TEST_CASE("rasr-calibrate --verify: a missing file fails and names it", "[verify]") {
  const fs::path work = rasr_test::scratch_dir("verify_missing");
  const fs::path dir = copy_inputs(work / "in");
  // The heading file under another name: the manifest's heading_predictions.csv is missing.
  fs::rename(dir / "heading_predictions.csv", dir / "heading.csv");
  std::string log;
  CHECK(verify(dir, work / "out", log, "heading.csv") == 1);
  CHECK_THAT(log, Contains("FAIL  heading_predictions.csv: missing file") &&
                      Contains("heading.csv: an input the manifest does not list"));
  CHECK_THAT(log, !Contains("reproduced the official submission"));

  // In the library: an input path that matches an entry by name but is not there.
  const auto m = rasr::io::read_frozen_manifest(kData / "frozen_artifacts_manifest.json");
  std::vector<fs::path> inputs;
  for (const auto& name : kInputs) inputs.push_back(dir / name);
  std::vector<std::string> lines;
  CHECK_FALSE(rasr::io::verify_inputs(m, inputs, [&](const rasr::io::VerifyCheck& c) { lines.push_back(c.line); }));
  REQUIRE(lines.size() == 5);
  CHECK_THAT(lines[4], Contains("FAIL  heading_predictions.csv: missing file " + (dir / "heading_predictions.csv").string()));
  CHECK_THAT(lines[0], Contains("ok    distance_head_a.csv: 1496228 bytes"));
  fs::remove_all(work);
}

TEST_CASE("--verify: empty, wrong-sized, special and doubly given inputs are FAIL lines naming the file", "[verify]") {
  const fs::path work = rasr_test::scratch_dir("verify_inputs");
  const fs::path dir = copy_inputs(work / "in");
  const auto m = rasr::io::read_frozen_manifest(kData / "frozen_artifacts_manifest.json");
  auto lines_for = [&](const std::vector<fs::path>& inputs) {
    std::vector<std::string> lines;
    CHECK_FALSE(rasr::io::verify_inputs(m, inputs, [&](const rasr::io::VerifyCheck& c) { lines.push_back(c.line); }));
    return lines;
  };
  std::vector<fs::path> inputs;
  for (const auto& name : kInputs) inputs.push_back(dir / name);

  rasr_test::write(dir / "distance_head_a.csv", "");
  rasr_test::write(dir / "distance_head_b.csv", read(kData / "distance_head_b.csv") + "0");
  fs::remove(dir / "distance_head_c.csv");
  REQUIRE(::mkfifo((dir / "distance_head_c.csv").c_str(), 0600) == 0);  // a blocking open would hang
  fs::remove(dir / "distance_head_d.csv");
  fs::create_directory(dir / "distance_head_d.csv");
  ::alarm(60);
  std::vector<std::string> lines = lines_for(inputs);
  ::alarm(0);
  REQUIRE(lines.size() == 5);
  CHECK_THAT(lines[0], Contains("FAIL  distance_head_a.csv (" + (dir / "distance_head_a.csv").string() + "): empty file"));
  CHECK_THAT(lines[1], Contains("FAIL  distance_head_b.csv") && Contains(std::to_string(m.files[1].bytes + 1) + " bytes, expected") &&
                           Contains("(not hashed)") && !Contains("sha256"));
  CHECK_THAT(lines[2], Contains("FAIL  distance_head_c.csv") && Contains("a named pipe (FIFO), not a regular file"));
  CHECK_THAT(lines[3], Contains("FAIL  distance_head_d.csv") && Contains("a directory, not a regular file"));
  CHECK_THAT(lines[4], Contains("ok    heading_predictions.csv"));

  // Two inputs of one file name: which is the artifact cannot be told, so neither is checked.
  fs::create_directories(work / "other");
  fs::copy_file(kData / "heading_predictions.csv", work / "other" / "heading_predictions.csv");
  inputs.push_back(work / "other" / "heading_predictions.csv");
  lines = lines_for(inputs);
  REQUIRE(lines.size() == 5);
  CHECK_THAT(lines[4], Contains("FAIL  heading_predictions.csv: 2 inputs of that name") &&
                           Contains((work / "other" / "heading_predictions.csv").string()));
  fs::remove_all(work);
}

TEST_CASE("--verify: a malformed manifest is a FAIL line naming the file and the key", "[verify]") {
  const fs::path work = rasr_test::scratch_dir("verify_manifest");
  std::string text = read(kData / "frozen_artifacts_manifest.json");
  const std::size_t at = text.find("\"bytes\": ");
  REQUIRE(at != std::string::npos);
  text.replace(at, 9, "\"bytes\": \"many\", \"was\": ");
  rasr_test::write(work / "manifest.json", text);
  std::string log;
  CHECK(verify(kData, work / "out", log, kInputs[4], work / "manifest.json") == 1);
  CHECK_THAT(log, Contains("FAIL  " + (work / "manifest.json").string() + ": key \"files[0].bytes\" missing or not") &&
                      Contains("NOT reproduced"));
  CHECK_THAT(log, !Contains("rasr-calibrate: error"));
  CHECK_FALSE(fs::exists(work / "out" / "result.zip"));
  fs::remove_all(work);
}

TEST_CASE("--verify: a failed output check leaves no result in --out", "[verify]") {
  const fs::path work = rasr_test::scratch_dir("verify_outputs");
  std::string text = read(kData / "frozen_artifacts_manifest.json");
  const auto m = rasr::io::read_frozen_manifest(kData / "frozen_artifacts_manifest.json");
  REQUIRE(m.result_txt_sha256.size() == 64);
  const std::size_t at = text.find(m.result_txt_sha256);
  REQUIRE(at != std::string::npos);
  text.replace(at, 64, std::string(64, '0'));
  rasr_test::write(work / "manifest.json", text);
  std::string log;
  CHECK(verify(kData, work / "out", log, kInputs[4], work / "manifest.json") == 1);
  CHECK(count_of(log, "ok    ") == 8);
  CHECK_THAT(log, Contains("FAIL  result.txt: sha256 d81df3af") && Contains("NOT reproduced"));
  // The inputs passed and were calibrated, but nothing of that result is left where a verified
  // one would be, nor its staging folder.
  for (const char* name : {"result.zip", "result.txt", "distance_col.csv", "heading_col.csv"}) {
    CHECK_FALSE(fs::exists(work / "out" / name));
  }
  for (const auto& entry : fs::directory_iterator(work / "out")) FAIL_CHECK("left in --out: " << entry.path());
  fs::remove_all(work);
}

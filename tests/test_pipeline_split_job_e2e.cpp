// rasr-pairuav end to end on a synthetic split (views cut from one real photograph, fixture
// MASt3R and heads): the same files as the tools chained by hand (rasr-extract --heading-out,
// rasr-heads, rasr-calibrate; rasr-heading predict for the ridge heading), a rerun that skips
// every stage, a run killed with SIGKILL mid-extraction that resumes to the same output, and
// the refusal to package failed pairs.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <nlohmann/json.hpp>

#include "pairuav_split.hpp"
#include "rasr/cpu_features.hpp"
#include "rasr/io/csv.hpp"

using namespace pairuav_test;
using Catch::Contains;

namespace {

nlohmann::json json_of(const fs::path& p) { return nlohmann::json::parse(read(p)); }

const char* kHeadNames[] = {"a", "b", "c", "d"};

// rasr-heads over the models folder, rasr-calibrate with the release defaults.
void chain_heads_and_calibrate(const SyntheticSplit& s, const fs::path& features, const fs::path& heading,
                               const fs::path& dir) {
  REQUIRE(run(tool("rasr-heads") + " --quiet --threads 2 --features " + q(features) + " --models " + q(s.models) +
                  " --out " + q(dir / "heads"),
              dir / "heads.log") == 0);
  std::string heads;
  for (const char* h : kHeadNames) heads += " " + q(dir / "heads" / ("distance_head_" + std::string(h) + ".csv"));
  const int rc = run(tool("rasr-calibrate") + " --quiet --heads" + heads + " --heading " + q(heading) + " --out " +
                         q(dir / "calibrated"),
                     dir / "calibrate.log");
  INFO(read(dir / "calibrate.log"));
  REQUIRE(rc == 0);
}

void check_same_outputs(const fs::path& job, const fs::path& chained_features, const fs::path& chained_heading,
                        const fs::path& chained) {
  CHECK(without_timing(job / "features.csv") == without_timing(chained_features));
  CHECK(read(job / "heading_predictions.csv") == read(chained_heading));
  for (const char* h : kHeadNames) {
    const std::string name = "distance_head_" + std::string(h) + ".csv";
    CHECK(read(job / "heads" / name) == read(chained / "heads" / name));
  }
  CHECK(read(job / "result.txt") == read(chained / "calibrated" / "result.txt"));
  CHECK(read(job / "result.zip") == read(chained / "calibrated" / "result.zip"));
}

}  // namespace

TEST_CASE("rasr-pairuav: one command equals the hand-chained tools, and resumes after SIGKILL", "[pairuav][e2e]") {
  const SyntheticSplit s("rasr_test_pairuav");
  REQUIRE(s.pairs == 14);
  const fs::path job = s.root / "job", chained = s.root / "chained";
  fs::create_directories(chained);

  // 1. The job.
  int rc = run(s.pairuav(job, "--flush-every 2"), s.root / "job.log");
  INFO(read(s.root / "job.log"));
  REQUIRE(rc == 0);
  const auto summary = json_of(job / "summary.json");
  CHECK(summary["rows"] == 14);
  CHECK(summary["total_pairs"] == 14);
  CHECK(summary["self_pairs"] == s.self_pairs);
  CHECK(summary["invalid_rows"] == 0);
  CHECK(summary["heading"] == "geometric");
  for (const char* st : {"extract", "heads", "calibrate"}) {
    CHECK(summary["stages"][st]["ran"] == true);
    CHECK(summary["stages"][st]["seconds"].get<double>() >= 0.0);
  }
  CHECK(lines(job / "result.txt") == 14);
  CHECK_FALSE(fs::exists(job / "invalid_rows.csv"));

  // Table 1's geometric rows from the extract-produced tables: rasr-fit fitted on a synthetic
  // calibration set scores the job folder, whose distance_geo the pose fit wrote.
  REQUIRE(run(tool("rasr-synth") + " --out " + q(s.root / "cal.csv") + " --rows 3000 --scenes 12 --seed 4",
              s.root / "synth.log") == 0);
  rc = run(tool("rasr-fit") + " --calib " + q(s.root / "cal.csv") + " --diag " + q(job) + " --no-plots --no-compare --out " +
               q(s.root / "fit"),
           s.root / "fit.log");
  INFO(read(s.root / "fit.log"));
  REQUIRE(rc == 0);
  {
    const auto report = json_of(s.root / "fit" / "report.json");
    REQUIRE(report["ablation"]["rows"] == 14);
    CHECK(report["ablation"]["self_pairs"] == s.self_pairs);
    // The raw row is distance_geo itself: its error from the files, self-pairs scored (0, 0).
    rasr::io::CsvReader features(job / "features.csv"), heading(job / "heading_predictions.csv");
    const std::size_t range = features.require_column("range_num"), a = features.require_column("image_a"),
                      b = features.require_column("image_b"), geo = heading.require_column("distance_geo");
    double error = 0;
    std::size_t rows = 0, nonzero = 0;
    while (features.next() && heading.next()) {
      const double d = features.number(range), g = heading.number(geo);
      nonzero += g != 0.0 ? 1 : 0;
      const double estimate = features.field(a) == features.field(b) ? 0.0 : g;
      error += std::abs(estimate - d) / std::max(std::abs(d), 0.5);
      ++rows;
    }
    REQUIRE(rows == 14);
    CHECK(nonzero == rows);
    // Table 1: Raw MASt3R on distance_geo and the global calibration (on the heads' global convex
    // combination); the global calibration on distance_geo beside them as two additions.
    std::size_t table1 = 0, on_geo = 0;
    for (const auto& m : report["ablation"]["methods"]) {
      if (m["proxy"] == "distance_geo") ++on_geo;
      if (m["paper"].is_null() || m["paper"]["table"] != 1) continue;
      ++table1;
      if (m["method"] == "raw_mast3r") {
        CHECK(m["proxy"] == "distance_geo");
        CHECK(m["distance_rel_error"].get<double>() == Approx(error / rows).epsilon(1e-9));
      }
    }
    CHECK(table1 == 2);
    CHECK(on_geo == 3);
    CHECK_THAT(read(s.root / "fit" / "report.md"), Contains("| 1 | Raw MASt3R, no calibration | no | distance_geo |"));
  }

  // 2. The tools chained by hand give the same bytes at every step.
  REQUIRE(run(tool("rasr-extract") + " --data-root " + q(s.root) + " --split test --backbone " +
                  q(s.models / "mast3r" / "model.pth") + " --image-size " + kImageSize + " --threads 2 --out " +
                  q(chained / "features.csv") + " --heading-out " + q(chained / "heading_predictions.csv"),
              chained / "extract.log") == 0);
  chain_heads_and_calibrate(s, chained / "features.csv", chained / "heading_predictions.csv", chained);
  check_same_outputs(job, chained / "features.csv", chained / "heading_predictions.csv", chained);

  // 3. A rerun finds every stage complete and changes nothing.
  const auto zip_time = fs::last_write_time(job / "result.zip");
  REQUIRE(run(s.pairuav(job), s.root / "rerun.log") == 0);
  const auto again = json_of(job / "summary.json");
  for (const char* st : {"extract", "heads", "calibrate"}) CHECK(again["stages"][st]["ran"] == false);
  CHECK(again["self_pairs"] == s.self_pairs);
  CHECK(fs::last_write_time(job / "result.zip") == zip_time);
  CHECK_THAT(read(s.root / "rerun.log"), Contains("skipped"));

  // 4. Killed with SIGKILL while extracting, then rerun: the same final output.
  const fs::path killed = s.root / "killed";
  const std::string command = "exec " + s.pairuav(killed, "--flush-every 1") + " > " + q(s.root / "killed.log") + " 2>&1";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  bool alive = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (std::chrono::steady_clock::now() < deadline) {
    if (::waitpid(pid, nullptr, WNOHANG) != 0) break;  // ended before we could kill it
    if (fs::exists(killed / "features.csv.partial") && data_lines(killed / "features.csv.partial") >= 3) {
      alive = ::kill(pid, SIGKILL) == 0;
      ::waitpid(pid, nullptr, 0);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  INFO(read(s.root / "killed.log"));
  REQUIRE(alive);  // else the kill tested nothing
  REQUIRE_FALSE(fs::exists(killed / "features.csv"));
  const std::size_t kept = data_lines(killed / "features.csv.partial");
  CHECK(kept < 14);
  rc = run(s.pairuav(killed), s.root / "resumed.log");
  INFO(read(s.root / "resumed.log"));
  REQUIRE(rc == 0);
  check_same_outputs(killed, chained / "features.csv", chained / "heading_predictions.csv", chained);
  CHECK_FALSE(fs::exists(killed / "features.csv.partial"));
}

TEST_CASE("rasr-pairuav: the ridge heading and the post-merge stages", "[pairuav][e2e]") {
  // The heads and calibration stages from a feature table made elsewhere (as after rasr-merge),
  // with the ridge baseline heading, against rasr-heading predict --non-finite mean.
  const SyntheticSplit s("rasr_test_pairuav_ridge", SplitSpec{{2, 2}});
  const fs::path job = s.root / "job", chained = s.root / "chained";
  fs::create_directories(chained);
  REQUIRE(run(tool("rasr-extract") + " --data-root " + q(s.root) + " --split test --backbone " +
                  q(s.models / "mast3r" / "model.pth") + " --image-size " + kImageSize + " --threads 2 --out " +
                  q(chained / "features.csv"),
              chained / "extract.log") == 0);
  REQUIRE(run(tool("rasr-heading") + " --quiet fit --features " + q(chained / "features.csv") + " --out " +
                  q(s.root / "ridge.json"),
              chained / "fit.log") == 0);
  REQUIRE(run(tool("rasr-heading") + " --quiet predict --non-finite mean --features " + q(chained / "features.csv") +
                  " --model " + q(s.root / "ridge.json") + " --out " + q(chained / "heading.csv"),
              chained / "predict.log") == 0);
  chain_heads_and_calibrate(s, chained / "features.csv", chained / "heading.csv", chained);

  fs::create_directories(job);
  fs::copy_file(chained / "features.csv", job / "features.csv");
  const std::string post = tool("rasr-pairuav") + " --stage heads,calibrate --models " + q(s.models) +
                           " --heading-model " + q(s.root / "ridge.json") + " --threads 2 --out " + q(job);
  const int rc = run(post, s.root / "job.log");
  INFO(read(s.root / "job.log"));
  REQUIRE(rc == 0);
  check_same_outputs(job, chained / "features.csv", chained / "heading.csv", chained);
  const auto summary = json_of(job / "summary.json");
  CHECK(summary["stages"]["extract"]["selected"] == false);
  CHECK_THAT(summary["heading"].get<std::string>(), Contains("ridge"));
  CHECK(summary["self_pairs"] == s.self_pairs);
  // Counts the table does not hold stop the calibration (which reruns: the counts are among its
  // settings) and leave the submission as it was.
  const auto zip_before = read(job / "result.zip");
  const std::string calibrate = tool("rasr-pairuav") + " --stage calibrate --models " + q(s.models) +
                                " --heading-model " + q(s.root / "ridge.json") + " --threads 2 --out " + q(job);
  CHECK(run(calibrate + " --expected-rows 99", s.root / "count.log") == 1);
  CHECK_THAT(read(s.root / "count.log"), Contains("features.csv has " + std::to_string(s.pairs) + " rows, expected 99"));
  CHECK(run(calibrate + " --expected-self-pairs 99", s.root / "count.log") == 1);
  CHECK_THAT(read(s.root / "count.log"), Contains("self-pair count mismatch") && Contains("expected 99"));
  CHECK(read(job / "result.zip") == zip_before);

  // Shards cannot run the later stages; the extract stage needs its inputs.
  CHECK(run(s.pairuav(s.root / "x", "--num-shards 3 --shard-id 0"), s.root / "err.log") == 1);
  CHECK_THAT(read(s.root / "err.log"), Contains("--stage extract") && Contains("rasr-merge"));
  CHECK(run(tool("rasr-pairuav") + " --models " + q(s.models) + " --out " + q(s.root / "y"), s.root / "err.log") == 1);
  CHECK_THAT(read(s.root / "err.log"), Contains("--data-root"));
  CHECK(run(tool("rasr-pairuav") + " --stage calibrate --models " + q(s.models) + " --out " + q(s.root / "y"),
            s.root / "err.log") == 1);
  CHECK_THAT(read(s.root / "err.log"), Contains("features.csv not found"));
  CHECK(run(tool("rasr-pairuav") + " --help", s.root / "help.log") == 0);
  CHECK_THAT(read(s.root / "help.log"), Contains("--stage") && Contains("--allow-invalid") && Contains("Slurm"));
}

TEST_CASE("rasr-pairuav: failed pairs stop the job before calibration unless allowed", "[pairuav][e2e]") {
  SplitSpec spec;
  spec.views_per_scene = {2};
  spec.missing_image = true;
  const SyntheticSplit s("rasr_test_pairuav_invalid", spec);
  REQUIRE(s.pairs == 5);
  const fs::path job = s.root / "job";
  CHECK(run(s.pairuav(job), s.root / "job.log") == 1);
  const std::string log = read(s.root / "job.log");
  INFO(log);
  CHECK_THAT(log, Contains("manifest_index 4") && Contains("gone.png") && Contains("--allow-invalid"));
  CHECK_FALSE(fs::exists(job / "result.zip"));
  CHECK_FALSE(fs::exists(job / "result.txt"));
  CHECK(json_of(job / "summary.json")["invalid_rows"] == 1);
  CHECK_THAT(read(job / "invalid_rows.csv"), Contains("4,scene1/p04.json,") && Contains("gone.png"));

  // --allow-invalid packages them (the extraction is not redone) and says how many.
  REQUIRE(run(s.pairuav(job, "--allow-invalid"), s.root / "allow.log") == 0);
  CHECK_THAT(read(s.root / "allow.log"), Contains("1 invalid rows were packaged"));
  const auto summary = json_of(job / "summary.json");
  CHECK(summary["invalid_rows"] == 1);
  CHECK(summary["stages"]["extract"]["ran"] == false);
  CHECK(summary["invalid_examples"][0]["manifest_index"] == 4);
  CHECK(lines(job / "result.txt") == 5);
}

TEST_CASE("rasr-pairuav: --precision bf16 reaches the backbone of the split job", "[pairuav][e2e]") {
  if (!rasr::CpuFeatures::detect().bf16()) {
    WARN("no AVX512-BF16 or AMX-BF16 on this CPU: bf16 cannot run here");
    return;
  }
  const SyntheticSplit s("rasr_test_pairuav_bf16");
  const fs::path job = s.root / "job", chained = s.root / "chained";
  fs::create_directories(chained);
  int rc = run(s.pairuav(job, "--stage extract --precision bf16 --dpt-conv winograd2"), s.root / "job.log");
  INFO(read(s.root / "job.log"));
  REQUIRE(rc == 0);
  const auto extract = [&](const std::string& flags, const fs::path& out) {
    return run(tool("rasr-extract") + " --data-root " + q(s.root) + " --split test --backbone " +
                   q(s.models / "mast3r" / "model.pth") + " --image-size " + kImageSize + " --threads 2 --out " +
                   q(out) + " " + flags,
               s.root / "extract.log");
  };
  REQUIRE(extract("--precision bf16 --dpt-conv winograd2", chained / "bf16.csv") == 0);
  REQUIRE(extract("", chained / "fp32.csv") == 0);
  // The job's table is rasr-extract's at the same precision, bit for bit, and bf16 is not fp32.
  CHECK(without_timing(job / "features.csv") == without_timing(chained / "bf16.csv"));
  CHECK(without_timing(chained / "bf16.csv") != without_timing(chained / "fp32.csv"));
  const auto settings = json_of(job / "summary.json")["stages"]["extract"]["settings"].dump();
  CHECK_THAT(settings, Contains("precision=bf16 dpt_conv=winograd2"));
  CHECK(json_of(job / "summary.json")["peak_rss_mb"].get<double>() > 1.0);
  // The arithmetic is part of what the extraction was made with: continuing it in fp32 is refused.
  fs::remove(job / "features.csv");
  rc = run(s.pairuav(job, "--stage extract"), s.root / "again.log");
  CHECK(rc != 0);
  CHECK_THAT(read(s.root / "again.log"), Contains("precision=bf16 dpt_conv=winograd2 before, precision=fp32 dpt_conv=winograd4 now"));
}

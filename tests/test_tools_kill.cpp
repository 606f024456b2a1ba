// Crash safety of the tools' outputs: rasr-heads and rasr-calibrate are SIGKILLed at seeded
// moments while they rewrite outputs an earlier run left; every output file must then hold the
// earlier run's bytes or the new run's, never a part of either. (rasr-extract's kill-and-resume
// test, which needs the backbone, is in test_pipeline_extract_e2e.cpp.)
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "kill_schedule.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using namespace std::string_literals;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kBin = RASR_BIN_DIR;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("rasr_test_kill_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The regular files of `dir` that are outputs (temporaries of a killed writer start with '.').
std::map<std::string, std::string> outputs(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name[0] != '.') out[name] = slurp(e.path());
  }
  return out;
}

// Runs `old_run` to completion into `dir`, then kills `new_run` ten times at seeded moments and
// checks after each kill that every output is the old or the new version, whole.
void check_kills(const fs::path& dir, const std::vector<std::string>& old_run, const std::vector<std::string>& new_run,
                 std::uint32_t seed) {
  // The two versions of every output, from uninterrupted runs.
  const fs::path fresh_new = dir.parent_path() / (dir.filename().string() + "_new");
  std::vector<std::string> to_fresh = new_run;
  for (auto& a : to_fresh) if (a == dir.string()) a = fresh_new.string();
  // The kill moments are spread over the fastest of three uninterrupted runs: on a loaded machine
  // one run's time can be several times another's, and a moment past the run's end checks nothing.
  double seconds = 0;
  REQUIRE(rasr::test::run_to_end(to_fresh, &seconds) == 0);
  const auto new_version = outputs(fresh_new);
  for (int i = 0; i < 2; ++i) {
    double again = 0;
    REQUIRE(rasr::test::run_to_end(to_fresh, &again) == 0);
    seconds = std::min(seconds, again);
  }
  REQUIRE(rasr::test::run_to_end(old_run) == 0);
  const auto old_version = outputs(dir);
  REQUIRE(!old_version.empty());
  REQUIRE(old_version.size() == new_version.size());
  std::size_t differ = 0;
  for (const auto& [name, bytes] : old_version) differ += bytes != new_version.at(name) ? 1 : 0;
  REQUIRE(differ > 0);

  // Ten kills must land during a run. A moment that misses (the run ended first) halves the span
  // for the next: up to 40 moments in all.
  std::size_t landed = 0;
  double scale = 1.0;
  for (double fraction : rasr::test::kill_schedule(seed, 40, 0.9)) {
    if (landed == 10) break;
    const double delay = scale * fraction * seconds;
    INFO("killed after " << delay << " s (an uninterrupted run takes " << seconds << " s)");
    if (rasr::test::run_and_kill(new_run, delay)) ++landed;
    else scale *= 0.5;
    for (const auto& [name, bytes] : outputs(dir)) {
      INFO(name);
      REQUIRE(old_version.count(name));
      CHECK((bytes == old_version.at(name) || bytes == new_version.at(name)));
    }
    // Put the old version back, so that the next kill again interrupts a real rewrite.
    REQUIRE(rasr::test::run_to_end(old_run) == 0);
  }
  CHECK(landed == 10);
  fs::remove_all(fresh_new);
}

}  // namespace

TEST_CASE("rasr-heads killed at random moments leaves earlier outputs whole", "[kill]") {
  const fs::path dir = fresh("heads");
  const fs::path out = dir / "out";
  const auto heads = [&](const std::string& limit) {
    return std::vector<std::string>{(kBin / "rasr-heads").string(), "--features", (kData / "heads" / "features.csv").string(),
                                    "--model", (kData / "heads" / "hierarchical.pt").string(), "--model",
                                    (kData / "heads" / "specialist.pt").string(), "--limit", limit, "--threads", "1",
                                    "--quiet", "--out", out.string()};
  };
  check_kills(out, heads("50"), heads("400"), 20260615);
  fs::remove_all(dir);
}

TEST_CASE("rasr-calibrate killed at random moments leaves earlier outputs whole", "[kill]") {
  const fs::path dir = fresh("calibrate");
  const fs::path cal = kData / "calibration";
  // The new run's heading file differs from the old one's in every heading.
  std::string heading = slurp(cal / "heading_predictions.csv");
  {
    std::string shifted;
    std::size_t pos = 0;
    bool first = true;
    while (pos < heading.size()) {
      const std::size_t end = heading.find('\n', pos);
      std::string line = heading.substr(pos, end - pos);
      if (!first) {
        const std::size_t comma = line.rfind(',');
        line = line.substr(0, comma + 1) + std::to_string(std::stod(line.substr(comma + 1)) + 37.0) + "\r";
      }
      first = false;
      shifted += line + "\n";
      pos = end + 1;
    }
    std::ofstream(dir / "heading_shifted.csv", std::ios::binary) << shifted;
  }
  const fs::path out = dir / "out";
  const auto calibrate = [&](const fs::path& heading_csv) {
    std::vector<std::string> argv = {(kBin / "rasr-calibrate").string(), "--heads"};
    for (const char* h : {"a", "b", "c", "d"}) argv.push_back((cal / (std::string("distance_head_") + h + ".csv")).string());
    for (const std::string& a : {"--heading"s, heading_csv.string(), "--quiet"s, "--out"s, out.string()}) argv.push_back(a);
    return argv;
  };
  check_kills(out, calibrate(cal / "heading_predictions.csv"), calibrate(dir / "heading_shifted.csv"), 20260616);
  fs::remove_all(dir);
}

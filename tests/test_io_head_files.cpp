// rasr-heads end to end: the built tool on the fixture features against the reference outputs,
// multi-file input, atomic outputs and error messages.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iterator>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "log_capture.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/batch/run_heads.hpp"
#include "rasr/io/head_files.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

// How many entries a folder holds (outputs plus any temporary a writer left).
std::size_t entries(const fs::path& dir) {
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

const fs::path kData = RASR_TEST_DATA;
const fs::path kHeads = kData / "heads";
const fs::path kTool = fs::path(RASR_BIN_DIR) / "rasr-heads";
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";

fs::path scratch() {
  static const fs::path d = [] {
    const fs::path p = fs::temp_directory_path() / ("rasr_test_io_head_files_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct Run {
  int rc;
  std::string out, err;
};

Run run(const std::string& args) {
  const fs::path out = scratch() / "stdout.txt", err = scratch() / "stderr.txt";
  const std::string cmd = "'" + kTool.string() + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) out.push_back(line);
  return out;
}

// Compares a tool output with a reference CSV: same columns (reference's metadata subset), same
// metadata text, range_pred within the fixture tolerance on every row.
void compare(const fs::path& got_path, const fs::path& expected_path) {
  INFO(got_path.string() << " vs " << expected_path.string());
  rasr::io::CsvReader got(got_path), want(expected_path);
  const std::size_t gp = got.require_column("range_pred"), wp = want.require_column("range_pred");
  std::vector<std::pair<std::size_t, std::size_t>> meta;
  for (std::size_t i = 0; i < want.header().size(); ++i) {
    if (i == wp) continue;
    meta.emplace_back(got.require_column(want.header()[i]), i);
  }
  std::size_t rows = 0;
  double worst = 0;
  while (want.next()) {
    REQUIRE(got.next());
    ++rows;
    for (const auto& [g, w] : meta) REQUIRE(got.field(g) == want.field(w));
    worst = std::max(worst, std::fabs(got.number(gp) - want.number(wp)));
  }
  CHECK_FALSE(got.next());
  CHECK(rows == 400);
  INFO("max |d| = " << worst);
  CHECK(worst <= 2e-4);
}

}  // namespace

TEST_CASE("rasr-heads --help explains the inputs", "[io_head_files]") {
  REQUIRE(fs::exists(kTool));
  const Run r = run("--help");
  CHECK(r.rc == 0);
  CHECK(r.out.find("--features") != std::string::npos);
  CHECK(r.out.find("--models") != std::string::npos);
  CHECK(r.out.find("distance_head_<name>.csv") != std::string::npos);
  const Run none = run("--features " + q(kHeads / "features.csv") + " --out " + q(scratch() / "x"));
  CHECK(none.rc != 0);
  CHECK(none.err.find("--models") != std::string::npos);
}

TEST_CASE("rasr-heads reproduces every reference head output", "[io_head_files][golden]") {
  const fs::path out = scratch() / "golden";
  const Run r = run("--features " + q(kHeads / "features.csv") + " --models " + q(kHeads) + " --model " +
                    q(kRelease / "distance_head_c.pt") + " --out " + q(out) +
                    " --quiet --threads 2 --block-rows 37");
  INFO(r.err);
  REQUIRE(r.rc == 0);
  CHECK(r.out.find("\"rows\": 400") != std::string::npos);
  for (const std::string name : {"hierarchical", "specialist", "bucket_hybrid", "public_mlp"}) {
    compare(out / ("distance_head_" + name + ".csv"), kHeads / ("expected_" + name + ".csv"));
  }
  compare(out / "distance_head_c.csv", kHeads / "expected_release_head_c.csv");
  // Header and line ends as Python's csv writer makes them (what rasr-calibrate consumes).
  const std::string c = slurp(out / "distance_head_c.csv");
  CHECK(c.rfind("manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,range_pred\r\n", 0) == 0);
  CHECK(lines(c).size() == 401);
  // No temporaries left behind.
  CHECK(entries(out) == 5);
}

TEST_CASE("Several feature files read as one table", "[io_head_files]") {
  const auto all = lines(slurp(kHeads / "features.csv"));
  REQUIRE(all.size() == 401);
  const fs::path a = scratch() / "part_a.csv", b = scratch() / "part_b.csv";
  {
    std::ofstream fa(a), fb(b);
    for (std::size_t i = 0; i < all.size(); ++i) {
      if (i <= 150) fa << all[i] << "\n";
      if (i == 0 || i > 150) fb << all[i] << "\n";
    }
  }
  const fs::path out = scratch() / "parts";
  const Run r = run("--features " + q(a) + " --features " + q(b) + " --model " +
                    q(kRelease / "distance_head_c.pt") + " --out " + q(out) + " --quiet --threads 1");
  INFO(r.err);
  REQUIRE(r.rc == 0);
  compare(out / "distance_head_c.csv", kHeads / "expected_release_head_c.csv");
}

TEST_CASE("rasr-heads errors name the file and keep earlier outputs", "[io_head_files][errors]") {
  const fs::path out = scratch() / "keep";
  fs::create_directories(out);
  const fs::path existing = out / "distance_head_c.csv";
  std::ofstream(existing) << "earlier result\n";

  SECTION("feature file missing columns") {
    const auto all = lines(slurp(kHeads / "features.csv"));
    const fs::path p = scratch() / "no_conf.csv";
    std::ofstream f(p);
    for (const auto& line : all) f << line.substr(0, line.rfind(',')) << "\n";  // drops the last column
    f.close();
    const Run r = run("--features " + q(p) + " --model " + q(kRelease / "distance_head_c.pt") + " --out " + q(out));
    CHECK(r.rc == 1);
    CHECK(r.err.find(p.string()) != std::string::npos);
    CHECK(r.err.find("missing 1 required feature column") != std::string::npos);
  }
  SECTION("a row cut short half-way through the file") {
    auto all = lines(slurp(kHeads / "features.csv"));
    const fs::path p = scratch() / "short_row.csv";
    std::ofstream f(p);
    for (std::size_t i = 0; i < all.size(); ++i) f << (i == 300 ? all[i].substr(0, 200) : all[i]) << "\n";
    f.close();
    const Run r = run("--features " + q(p) + " --model " + q(kRelease / "distance_head_c.pt") + " --out " +
                      q(out) + " --block-rows 16 --threads 1");
    CHECK(r.rc == 1);
    CHECK(r.err.find(p.string()) != std::string::npos);
    CHECK(r.err.find("row 300") != std::string::npos);
  }
  SECTION("a damaged checkpoint") {
    const std::string good = slurp(kRelease / "distance_head_c.pt");
    const fs::path p = scratch() / "distance_head_c.pt";
    std::ofstream(p, std::ios::binary) << good.substr(0, good.size() / 3);
    const Run r = run("--features " + q(kHeads / "features.csv") + " --model " + q(p) + " --out " + q(out));
    CHECK(r.rc == 1);
    CHECK(r.err.find(p.string()) != std::string::npos);
  }
  // The earlier output is untouched and no temporary is left.
  CHECK(slurp(existing) == "earlier result\n");
  CHECK(entries(out) == 1);
}

TEST_CASE("run_heads sends its progress to the options' log sink, nothing to stderr", "[heads_tool]") {
  rasr::batch::HeadRunOptions options;
  options.threads = 1;
  rasr_test::LogCapture log;
  options.log = log.sink();
  const fs::path out = scratch() / "logged";
  log.run([&] {
    rasr::batch::run_heads({rasr::io::load_distance_head(kRelease / "distance_head_c.pt")}, {kHeads / "features.csv"}, out,
                        options);
  });
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "rasr-heads: "));
  CHECK(log.defaults.empty());
  CHECK(log.stderr_text.empty());
  compare(out / "distance_head_c.csv", kHeads / "expected_release_head_c.csv");
}

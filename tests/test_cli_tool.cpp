// The tools' shared plumbing (src/cli/tool.hpp) and what every tool promises: --version, the
// documented exit codes (0, 1, 2), `rasr-<tool>: error: ...`, and the old flag spellings.
#include <catch2/catch.hpp>

#include <CLI/CLI.hpp>

#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <future>
#include <string>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/cpu_features.hpp"
#include "file_helpers.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/io/progress.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

struct Ran {
  int code = -1;
  std::string out;  // stdout and stderr together
};

// run() without Catch2 assertions, for other threads: code -1 when the command could not start.
Ran run_quietly(const std::string& command) {
  Ran r;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) r.out += buf.data();
  const int status = ::pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

Ran run(const std::string& command) {
  Ran r;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::array<char, 4096> buf;
  while (std::fgets(buf.data(), buf.size(), pipe)) r.out += buf.data();
  const int status = ::pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// Every tool and benchmark the build made ("rasr-calibrate", "rasr-bench-heads", ...).
std::vector<std::string> all_tools() {
  std::vector<std::string> out;
  std::string list = RASR_ALL_TOOLS;
  for (std::size_t start = 0; start < list.size();) {
    const std::size_t end = std::min(list.find(',', start), list.size());
    out.push_back(list.substr(start, end - start));
    start = end + 1;
  }
  return out;
}


std::optional<int> parse(CLI::App& app, std::vector<const char*> args, const std::vector<rasr::cli::Renamed>& r = {}) {
  args.insert(args.begin(), "rasr-test");
  return rasr::cli::parse(app, "rasr-test", static_cast<int>(args.size()), args.data(), r);
}

}  // namespace

TEST_CASE("cli: renamed flags keep working, in both forms, with one note each") {
  const char* argv[] = {"rasr-x", "--config", "a.json", "--checkpoint=m.pth", "--config", "b.json", "--", "--config"};
  const auto args = rasr::cli::rename_flags("rasr-x", 8, argv, {{"--config", "--calibration"}, {"--checkpoint", "--backbone"}});
  CHECK(args == std::vector<std::string>{"--calibration", "a.json", "--backbone=m.pth", "--calibration", "b.json", "--",
                                         "--config"});
  CLI::App app;
  std::string calibration;
  app.add_option("--calibration", calibration);
  CHECK_FALSE(parse(app, {"--config", "c.json"}, {{"--config", "--calibration"}}).has_value());
  CHECK(calibration == "c.json");
}

TEST_CASE("cli: usage errors give 2, --help and --version 0") {
  std::string required;
  auto make = [&](CLI::App& app) { app.add_option("--need", required)->required(); };
  CLI::App a, b, c, d;
  make(a), make(b), make(c), make(d);
  CHECK(parse(a, {"--unknown"}) == 2);
  CHECK(parse(b, {}) == 2);  // missing required
  CHECK(parse(c, {"--version"}) == 0);
  CHECK(parse(d, {"--help"}) == 0);
  CLI::App e;
  int n = 0;
  e.add_option("--n", n);
  CHECK(parse(e, {"--n", "seven"}) == 2);  // a bad value
  CHECK_FALSE(parse(e, {"--n", "7"}).has_value());
  CHECK(n == 7);
}

TEST_CASE("cli: version text, guarded main, vectors, geometric flags") {
  const std::string v = rasr::cli::version_text("rasr-x");
  CHECK_THAT(v, Catch::StartsWith("rasr-x ") && Catch::Contains("(git ") && Catch::Contains("precisions on this CPU: fp32"));
  CHECK(rasr::cli::cpu_precisions().front() == "fp32");
  // bf16 is offered exactly where the backbone accepts it (the same CpuFeatures).
  CHECK(rasr::cli::cpu_precisions().size() == (rasr::CpuFeatures::detect().bf16() ? 2u : 1u));
  CHECK(rasr::cli::guarded("rasr-x", [] { return 0; }) == 0);
  CHECK(rasr::cli::guarded("rasr-x", []() -> int { throw std::runtime_error("boom"); }) == 1);
  CHECK(rasr::cli::guarded("rasr-x", []() -> int { throw std::bad_alloc(); }) == 1);
  CHECK(rasr::cli::parse_vector3("0,0,1", "--v") == Eigen::Vector3d(0, 0, 1));
  CHECK_THROWS_WITH(rasr::cli::parse_vector3("0,1", "--v"), Catch::Contains("three numbers"));
  CHECK_THROWS_WITH(rasr::cli::parse_vector3("0,0,0", "--v"), Catch::Contains("must not be zero"));
  CHECK_THROWS_AS(rasr::cli::parse_vector3("1,2,3,4", "--v"), rasr::InvalidArgument);

  rasr::heading::GeometricOptions g;
  CLI::App app;
  rasr::cli::add_geometric_options(app, g);
  CHECK_FALSE(parse(app, {"--vertical-axis", "0,0,1", "--rigid", "--min-confidence", "1.5"}).has_value());
  CHECK(g.vertical_axis == Eigen::Vector3d(0, 0, 1));
  CHECK_FALSE(g.with_scale);
  CHECK(g.min_confidence == 1.5);
  CLI::App spaced;
  rasr::cli::add_geometric_options(spaced, g);
  CHECK_FALSE(parse(spaced, {"--vertical-axis", "1", "0", "0"}).has_value());
  CHECK(g.vertical_axis == Eigen::Vector3d(1, 0, 0));
  CLI::App bad;
  rasr::cli::add_geometric_options(bad, g);
  CHECK(parse(bad, {"--vertical-axis", "0,0"}) == 2);
}

TEST_CASE("progress: three significant figures, h:mm:ss, lines through the sink") {
  CHECK(rasr::io::three_significant(0.1234) == "0.123");
  CHECK(rasr::io::three_significant(0.0999) == "0.0999");
  CHECK(rasr::io::three_significant(1.2345) == "1.23");
  CHECK(rasr::io::three_significant(12.345) == "12.3");
  CHECK(rasr::io::three_significant(123.45) == "123");
  CHECK(rasr::io::three_significant(12345.0) == "1.23e+04");
  CHECK(rasr::io::hours_minutes_seconds(7.4) == "0:00:07");
  CHECK(rasr::io::hours_minutes_seconds(3723) == "1:02:03");
  CHECK(rasr::io::hours_minutes_seconds(100000) == "27:46:40");
  std::vector<std::pair<rasr::LogLevel, std::string>> lines;
  rasr::io::Progress p("job", 1000, "pairs", [&](rasr::LogLevel l, std::string_view t) { lines.emplace_back(l, t); });
  CHECK(p.line(10, 100.0, false) == "job: 10 pairs of 1000 (1.0%), 0.1 pairs/s, ETA 2:45:00");
  CHECK(p.line(1000, 4000.0, true) == "job: 1000 pairs of 1000 (100.0%), 0.25 pairs/s, 1:06:40");
  p.finish();
  REQUIRE(lines.size() == 1);  // stderr is not a terminal here: only the final line so soon
  CHECK(lines[0].first == rasr::LogLevel::info);
  CHECK_THAT(lines[0].second, Catch::StartsWith("job: 0 pairs of 1000"));
}

// The CLI rule (docs/tools.md, "Exit codes"): over every tool and benchmark, --version exits 0 naming
// the tool, an unknown flag and a stray argument exit 2 with "usage error", and every tool that
// prints progress takes --quiet.
TEST_CASE("the CLI rule, over every tool and benchmark") {
  const auto all = all_tools();
  // Every build makes the torch-free tools; LibTorch builds and benchmark builds make more.
  REQUIRE(all.size() >= 8);
  for (const char* t : {"rasr-calibrate", "rasr-merge", "rasr-eval", "rasr-heads"}) {
    CHECK(std::find(all.begin(), all.end(), t) != all.end());
  }
  // The tools that print progress on stderr (the others print only their report and errors).
  const std::vector<std::string> progress = {"rasr-backbone", "rasr-calibrate", "rasr-extract", "rasr-fit",
                                             "rasr-heading",  "rasr-heads",     "rasr-merge",   "rasr-pairuav",
                                             "rasr-run"};
  struct Runs {
    Ran version, unknown, stray, help;
  };
  // The tools start at the same time: a LibTorch tool takes seconds to load even for --version.
  std::vector<std::future<Runs>> pending;
  for (const auto& t : all) {
    const std::string exe = (fs::path(RASR_BIN_DIR) / t).string();
    const bool prints_progress = std::find(progress.begin(), progress.end(), t) != progress.end();
    pending.push_back(std::async(std::launch::async, [exe, prints_progress] {
      Runs r;
      r.version = run_quietly(exe + " --version");
      r.unknown = run_quietly(exe + " --no-such-flag");
      r.stray = run_quietly(exe + " stray-argument");
      if (prints_progress) r.help = run_quietly(exe + " --help");
      return r;
    }));
  }
  for (std::size_t i = 0; i < all.size(); ++i) {
    const std::string& t = all[i];
    INFO(t);
    const Runs r = pending[i].get();
    CHECK(r.version.code == 0);
    CHECK_THAT(r.version.out, Catch::StartsWith(t + " ") && Catch::Contains("(git "));
    for (const Ran* bad : {&r.unknown, &r.stray}) {
      CHECK(bad->code == 2);
      CHECK_THAT(bad->out, Catch::Contains(t + ": usage error:"));
    }
    if (std::find(progress.begin(), progress.end(), t) != progress.end()) {
      CHECK(r.help.code == 0);
      CHECK_THAT(r.help.out, Catch::Contains("--quiet"));
    }
  }
}

TEST_CASE("every tool: --version, exit 2 for usage errors, 1 with 'rasr-<tool>: error:' for bad input") {
  const fs::path dir = rasr_test::scratch_dir("cli");
  rasr_test::write(dir / "bad.csv", "not,a\nvalid");
  // --version and usage errors: "the CLI rule" above. The version text's second line:
  CHECK_THAT(run((fs::path(RASR_BIN_DIR) / "rasr-calibrate").string() + " --version").out,
             Catch::Contains("precisions on this CPU: fp32"));
  // Input errors: exit 1 and the tool's name.
  const std::string calibrate = (fs::path(RASR_BIN_DIR) / "rasr-calibrate").string();
  const Ran bad = run(calibrate + " --heads " + (dir / "bad.csv").string() + " --heading " + (dir / "bad.csv").string() +
                      " --out " + (dir / "out").string());
  CHECK(bad.code == 1);
  CHECK_THAT(bad.out, Catch::Contains("rasr-calibrate: error: "));
  // 0.1.0's old spellings are gone in 0.2.0: a usage error, not a silent fallback.
  const Ran old = run(calibrate + " --config " + (dir / "missing.json").string() + " --heads " +
                      (dir / "bad.csv").string() + " --heading " + (dir / "bad.csv").string() + " --out " +
                      (dir / "out").string());
  CHECK(old.code == 2);
  CHECK_THAT(old.out, Catch::Contains("rasr-calibrate: usage error:") && Catch::Contains("--config"));
}

namespace c10 {  // stands in for LibTorch's error type (test_cli_tool does not link LibTorch)
struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};
}  // namespace c10

TEST_CASE("rethrow_as_error: dependency failures become rasr::DependencyError, keeping their text") {
  auto translated = [](auto thrown) -> std::string {
    try {
      try {
        throw thrown;
      } catch (...) {
        rasr::rethrow_as_error("Navigator::navigate");
      }
    } catch (const rasr::DependencyError& e) {
      return std::string("dependency: ") + e.what();
    } catch (const rasr::InputError& e) {
      return std::string("input: ") + e.what();
    }
    return "nothing";
  };
  CHECK(translated(c10::Error("shape mismatch")) ==
        "dependency: Navigator::navigate: LibTorch (c10::Error): shape mismatch");
  CHECK(translated(std::bad_alloc()) == "dependency: Navigator::navigate: out of memory (std::bad_alloc)");
  CHECK(translated(rasr::InputError("a.png: bad")) == "input: a.png: bad");  // rasr errors pass unchanged
  CHECK(translated(7) == "dependency: Navigator::navigate: int (not a std::exception)");
}

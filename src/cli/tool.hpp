#pragma once
// The command-line plumbing every rasr tool shares (rasr::cli, built for tools/ only, not
// installed): --version, parsing with the documented exit codes, the old flag spellings kept for
// one release, the error-catching main, and the few value parsers more than one tool needs.
//
//   int main(int argc, char** argv) {
//     CLI::App app{"rasr-x: ..."};
//     ... app.add_option(...) ...
//     if (auto rc = rasr::cli::parse(app, "rasr-x", argc, argv, {{"--calib", "--calibration-table"}})) return *rc;
//     return rasr::cli::guarded("rasr-x", [&] { ...; return 0; });
//   }
//
// Exit codes (docs/tools.md, "Exit codes"): 0 success (and --help, --version); 1 an input or runtime
// error (`rasr-x: error: ...` on stderr); 2 a usage error: an unknown flag, a missing required
// flag, a bad value (`rasr-x: usage error: ...`).
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "rasr/backbone.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/log.hpp"

namespace CLI {
class App;
}

namespace rasr::cli {

// An old flag spelling and the flag that replaces it.
struct Renamed {
  std::string old_name;
  std::string new_name;
};

// "rasr-x 0.2.0 (git abc1234)\nprecisions on this CPU: fp32, bf16\n".
std::string version_text(const std::string& tool);
// The backbone precisions this CPU runs natively: "fp32", and "bf16" with AVX512-BF16 or AMX-BF16.
std::vector<std::string> cpu_precisions();

// Adds --version, rewrites the renamed flags (with a deprecation note on stderr, once per flag)
// installs stderr_sink() as the log sink, and parses. Returns the exit code when the tool should stop now: 0 after --help or --version,
// 2 after a usage error (reported on stderr); empty when it should run.
std::optional<int> parse(CLI::App& app, const std::string& tool, int argc, const char* const* argv,
                         const std::vector<Renamed>& renamed = {});

// Prints rasr's log lines on stderr: progress redrawn in place on a terminal, plain lines
// otherwise; warnings prefixed "warning: ". parse() installs it as rasr::io::log_sink().
LogSink stderr_sink();
// stderr_sink() for warnings only: what a tool's --quiet installs (progress and info dropped).
LogSink quiet_sink();

// Runs `body`; any exception is reported as `tool: error: what` on stderr and gives exit code 1.
int guarded(const std::string& tool, const std::function<int()>& body);

// The camera-mount flags of the geometric heading, the same on every tool that runs it:
// --vertical-axis X,Y,Z (or X Y Z), --min-confidence, --robust-iterations, --outlier-sigmas,
// --rigid. A bad axis is a usage error.
void add_geometric_options(CLI::App& app, heading::GeometricOptions& options);

// The backbone's arithmetic flags, the same on every tool that runs MASt3R: --precision (fp32 or
// bf16) and --dpt-conv (winograd4, winograd2 or direct), into the given strings (defaults kept),
// for rasr::backbone::parse_precision and parse_dpt_conv.
struct BackboneFlags {
  std::string precision = "fp32";
  std::string dpt_conv = "winograd4";
  // Parsed (rasr::InvalidArgument for a bad value): what Mast3r::load takes. Inline, so that
  // only tools that load a backbone link rasr::backbone.
  backbone::Options options() const {
    return {backbone::parse_precision(precision), backbone::parse_dpt_conv(dpt_conv)};
  }
};
void add_backbone_options(CLI::App& app, BackboneFlags& flags);

// "X,Y,Z" as a vector (--vertical-axis); throws rasr::InvalidArgument naming `flag`.
Eigen::Vector3d parse_vector3(const std::string& text, const std::string& flag);

// The arguments with the renamed flags replaced (also in --old=value form), and a note on
// stderr for each old spelling used. For parse(); exposed for its test.
std::vector<std::string> rename_flags(const std::string& tool, int argc, const char* const* argv,
                                      const std::vector<Renamed>& renamed);

}  // namespace rasr::cli

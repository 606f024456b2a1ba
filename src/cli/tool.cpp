#include "cli/tool.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <new>

#include <unistd.h>

#include "rasr/cpu_features.hpp"
#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/version.hpp"

namespace rasr::cli {

std::vector<std::string> cpu_precisions() {
  std::vector<std::string> out{"fp32"};
  if (CpuFeatures::detect().bf16()) out.push_back("bf16");  // what backbone::require_precision accepts
  return out;
}

std::string version_text(const std::string& tool) {
  std::string precisions;
  for (const auto& p : cpu_precisions()) precisions += (precisions.empty() ? "" : ", ") + p;
  return fmt::format("{} {}\nprecisions on this CPU: {}", tool, rasr::version(), precisions);
}

std::vector<std::string> rename_flags(const std::string& tool, int argc, const char* const* argv,
                                      const std::vector<Renamed>& renamed) {
  std::vector<std::string> args;
  std::vector<std::string> noted;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--") {  // the rest is positional
      for (; i < argc; ++i) args.emplace_back(argv[i]);
      break;
    }
    for (const auto& r : renamed) {
      const bool exact = arg == r.old_name;
      if (!exact && arg.rfind(r.old_name + "=", 0) != 0) continue;
      arg = r.new_name + arg.substr(r.old_name.size());
      if (std::find(noted.begin(), noted.end(), r.old_name) == noted.end()) {
        std::fprintf(stderr, "%s: note: %s is deprecated and will be removed; use %s\n", tool.c_str(),
                     r.old_name.c_str(), r.new_name.c_str());
        noted.push_back(r.old_name);
      }
      break;
    }
    args.push_back(std::move(arg));
  }
  return args;
}

LogSink stderr_sink() {
  const bool terminal = ::isatty(STDERR_FILENO) != 0;
  auto open_line = std::make_shared<bool>(false);  // a progress line awaits its end on the terminal
  return [terminal, open_line](LogLevel level, std::string_view text) {
    if (level == LogLevel::progress && terminal) {
      std::fprintf(stderr, "\r%.*s\033[K", static_cast<int>(text.size()), text.data());
      *open_line = true;
    } else {
      if (*open_line) std::fputc('\n', stderr);
      *open_line = false;
      std::fprintf(stderr, "%s%.*s\n", level == LogLevel::warning ? "warning: " : "", static_cast<int>(text.size()),
                   text.data());
    }
    std::fflush(stderr);
  };
}

LogSink quiet_sink() {
  return [sink = stderr_sink()](LogLevel level, std::string_view text) {
    if (level == LogLevel::warning) sink(level, text);
  };
}

std::optional<int> parse(CLI::App& app, const std::string& tool, int argc, const char* const* argv,
                         const std::vector<Renamed>& renamed) {
  io::set_log_sink(stderr_sink());
  app.set_version_flag("--version", version_text(tool), "print the version, git commit and supported precisions");
  std::vector<std::string> args = rename_flags(tool, argc, argv, renamed);
  std::reverse(args.begin(), args.end());  // CLI11 takes the vector last argument first
  try {
    app.parse(args);
  } catch (const CLI::Success& e) {  // --help, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: usage error: %s\nRun with --help for the flags.\n", tool.c_str(), e.what());
    return 2;
  }
  return std::nullopt;
}

int guarded(const std::string& tool, const std::function<int()>& body) {
  try {
    return body();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: error: out of memory\n", tool.c_str());
  } catch (const std::exception& e) {  // rasr::Error, and anything a dependency let through
    std::fprintf(stderr, "%s: error: %s\n", tool.c_str(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%s: error: unknown exception\n", tool.c_str());
  }
  return 1;
}

void add_geometric_options(CLI::App& app, heading::GeometricOptions& options) {
  app.add_option_function<std::vector<std::string>>(
         "--vertical-axis",
         [&options](const std::vector<std::string>& parts) {
           std::string text;
           for (const auto& p : parts) text += (text.empty() ? "" : ",") + p;
           try {
             options.vertical_axis = parse_vector3(text, "--vertical-axis");
           } catch (const Error& e) {
             throw CLI::ValidationError(e.what());
           }
         },
         "camera vertical axis X,Y,Z in the OpenCV camera frame (x right, y down, z forward): 0,1,0 (default) for "
         "a forward camera, 0,0,1 for a nadir camera")
      ->expected(1, 3);
  app.add_option("--min-confidence", options.min_confidence, "geometric heading: drop points below this confidence")
      ->capture_default_str();
  app.add_option("--robust-iterations", options.robust_iterations, "geometric heading: outlier-rejection refits (0: plain fit)")
      ->capture_default_str();
  app.add_option("--outlier-sigmas", options.outlier_sigmas, "geometric heading: outlier threshold in robust sigmas")
      ->capture_default_str();
  app.add_flag_callback("--rigid", [&options] { options.with_scale = false; },
                        "geometric heading: fit a rigid motion (no scale) instead of a similarity");
}

void add_backbone_options(CLI::App& app, BackboneFlags& flags) {
  app.add_option("--precision", flags.precision,
                 "backbone arithmetic: fp32, or bf16 (encoder/decoder matmuls; needs AVX512-BF16 or AMX-BF16)")
      ->check(CLI::IsMember({"fp32", "bf16"}))
      ->capture_default_str();
  app.add_option("--dpt-conv", flags.dpt_conv,
                 "the DPT heads' 3x3 convolutions: winograd4 (Winograd F(4x4,3x3), 4x fewer multiplications; "
                 "oneDNN's own kernel where it has one, as on AVX-512), "
                 "winograd2 (F(2x2,3x3)) or direct (LibTorch's convolution); all fp32, equal to float rounding")
      ->check(CLI::IsMember({"winograd4", "winograd2", "direct"}))
      ->capture_default_str();
}

Eigen::Vector3d parse_vector3(const std::string& text, const std::string& flag) {
  Eigen::Vector3d v;
  std::size_t start = 0;
  for (int i = 0; i < 3; ++i) {
    const std::size_t comma = text.find(',', start);
    const std::string part = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!io::try_parse_double(part, v[i]) || !std::isfinite(v[i]) || (i < 2) == (comma == std::string::npos)) {
      throw InvalidArgument(fmt::format("{} '{}': expected three numbers X,Y,Z", flag, text));
    }
    start = comma + 1;
  }
  if (v.norm() == 0) throw InvalidArgument(fmt::format("{} '{}': the axis must not be zero", flag, text));
  return v;
}

}  // namespace rasr::cli

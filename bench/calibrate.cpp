// rasr-bench-calibrate: throughput of the per-pair command calibration at the official test-set
// size (2,773,116 rows), in memory and as the full CSV -> result.zip run of rasr-calibrate.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <vector>

#include "cli/tool.hpp"
#include "rasr/calibration.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/io/progress.hpp"

namespace fs = std::filesystem;

namespace {
using rasr::seconds_since;

// Candidates spread over every bucket and sign, like real head outputs.
std::vector<double> make_candidates(std::size_t rows, std::uint32_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> step(-264, 264);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> c(rows * 5);
  for (std::size_t i = 0; i < rows; ++i) {
    const double truth = -step(rng) / 2.0;
    for (int h = 0; h < 4; ++h) c[i * 5 + h] = truth * (1.0 + 0.02 * noise(rng)) + 0.5 * noise(rng);
    c[i * 5 + 4] = std::remainder(4.0 * step(rng) + 3.0 * noise(rng), 360.0);
  }
  return c;
}

void write_inputs(const fs::path& dir, const std::vector<double>& c, std::size_t rows) {
  using rasr::io::LineEnd;
  const char* names[] = {"distance_head_a.csv", "distance_head_b.csv", "distance_head_c.csv", "distance_head_d.csv",
                         "heading_predictions.csv"};
  for (int f = 0; f < 5; ++f) {
    rasr::io::CsvFile file(dir / names[f]);
    std::string lines = rasr::io::csv_header(
        {"manifest_index", "scene_id", "pair_id", "image_a", "image_b", f < 4 ? "range_pred" : "heading_pred"}, LineEnd::crlf);
    for (std::size_t i = 0; i < rows; ++i) {
      const std::size_t scene = i / 10000;
      const std::size_t b = i % 53 == 0 ? i : i + 7;  // about 2% self-pairs
      rasr::io::CsvLine<std::string>(lines, LineEnd::crlf)
          .integer(static_cast<long long>(i))
          .text(fmt::format("scene{}", scene))
          .text(fmt::format("p{}", i))
          .text(fmt::format("scene{}/img_{:05d}.jpeg", scene, i % 100000))
          .text(fmt::format("scene{}/img_{:05d}.jpeg", scene, b % 100000))
          .fixed(c[i * 5 + f], 6)
          .end();
      file.write_if_large(lines);
    }
    file.write_all(lines);
    file.commit();
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rasr-bench-calibrate: rows/s of the command calibration, in memory and CSV -> result.zip"};
  std::size_t rows = 2773116;
  std::string work = (fs::temp_directory_path() / "rasr_bench_calibrate").string();
  bool keep = false;
  app.add_option("--rows", rows, "rows to generate (default: the official test set size)");
  app.add_option("--work-dir", work, "scratch directory for the generated CSVs and outputs");
  app.add_flag("--keep", keep, "keep the generated files");
  if (auto rc = rasr::cli::parse(app, "rasr-bench-calibrate", argc, argv)) return *rc;

  try {
    const rasr::Calibration cal = rasr::io::load_release_calibration();
    const auto c = make_candidates(rows, 2026);

    auto t0 = std::chrono::steady_clock::now();
    double checksum = 0;
    for (std::size_t i = 0; i < rows; ++i) {
      const rasr::Command cmd = cal.command(rasr::Span<double>(&c[i * 5], 4), c[i * 5 + 4]);
      checksum += cmd.distance_m + cmd.heading_deg;
    }
    const double in_memory = seconds_since(t0);
    fmt::print("in_memory_rows_per_second={:.0f} seconds={:.3f} rows={} checksum={:.3f}\n", rows / in_memory, in_memory, rows,
               checksum);

    const fs::path dir(work);
    fs::create_directories(dir);
    t0 = std::chrono::steady_clock::now();
    write_inputs(dir, c, rows);
    fmt::print("generated_inputs_seconds={:.3f} dir={}\n", seconds_since(t0), dir.string());

    rasr::batch::CalibrateFilesOptions options;
    for (const char* h : {"a", "b", "c", "d"}) options.head_csvs.push_back(dir / fmt::format("distance_head_{}.csv", h));
    options.heading_csv = dir / "heading_predictions.csv";
    options.out_dir = dir / "out";
    options.expected_rows = rows;
    options.progress = false;
    t0 = std::chrono::steady_clock::now();
    const auto report = rasr::batch::calibrate_files(cal, options);
    const double full = seconds_since(t0);
    fmt::print("file_run_rows_per_second={:.0f} seconds={:.3f} rows={} self_pairs={} (CSV in, result.zip out)\n",
               report.rows / full, full, report.rows, report.self_pairs);
    if (!keep) fs::remove_all(dir);
  } catch (const rasr::Error& e) {
    std::fprintf(stderr, "rasr-bench-calibrate: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

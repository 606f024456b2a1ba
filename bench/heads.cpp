// rasr-bench-heads: rows/s of a distance head (default: the released distance_head_c.pt) on one
// and on two threads, evaluation alone (features already parsed) and end to end (CSV parse,
// evaluation, output formatting and writing, as rasr-heads runs it), with the table reader's
// own share (splitting rows, no number conversion) and the page faults of each run.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <random>
#include <thread>
#include <time.h>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/batch/run_heads.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/paths.hpp"
#include "rasr/io/progress.hpp"

namespace fs = std::filesystem;
using rasr::Clock;

namespace {

using rasr::seconds_since;

// CPU seconds used by the whole process: on a shared, loaded machine rows per CPU-second is the
// per-core rate that wall time hides.
double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Minor page faults of the process so far: buffers that are re-allocated show up here.
long minor_faults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

struct Timing {
  double wall = 1e30, cpu = 1e30;
  long faults = 0;
  void keep_best(double w, double c, long f = 0) {
    if (w < wall) faults = f;
    wall = std::min(wall, w);
    cpu = std::min(cpu, c);
  }
};

// A feature CSV of `rows` rows: metadata columns, is_valid, then the head's features. Values are
// drawn around the head's training mean/std and printed with `digits` significant digits (real
// files average ~8-18 characters per value; Python's repr of a double writes up to 17).
void write_synthetic_csv(const fs::path& path, const rasr::io::DistanceHead& head, std::size_t rows, int digits) {
  using rasr::io::LineEnd;
  std::vector<std::string> columns{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a", "image_b", "is_valid"};
  columns.insert(columns.end(), head.feature_names().begin(), head.feature_names().end());
  rasr::io::CsvFile file(path);
  std::string lines = rasr::io::csv_header(columns, LineEnd::lf);
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (std::size_t r = 0; r < rows; ++r) {
    rasr::io::CsvLine<std::string> line(lines, LineEnd::lf);
    line.integer(static_cast<long long>(r)).integer(static_cast<long long>(r % 97)).text(fmt::format("{:04d}", r));
    line.text(fmt::format("{}/{:04d}.json", r % 97, r)).text(fmt::format("a{}.jpeg", r)).text(fmt::format("b{}.jpeg", r));
    line.raw("True");
    for (Eigen::Index j = 0; j < head.input_dim(); ++j) line.general(head.mean()[j] + head.stddev()[j] * normal(rng), digits);
    line.end();
    file.write_if_large(lines);
  }
  file.write_all(lines);
  file.commit();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rasr-bench-heads: throughput of a distance head in rows/s.\n"
      "  eval: features already in memory (parse excluded), block sizes 256/512/1024;\n"
      "  end-to-end: rasr-heads' pipeline on a CSV (parse, evaluation, output) included.\n"
      "Both on 1 and 2 threads. Timings are the best of --repeats runs.\n"};
  std::string model, features;
  std::size_t eval_rows = 200000, csv_rows = 50000;
  int repeats = 3, digits = 9;
  app.add_option("--model", model, "head checkpoint (default: bundled release distance_head_c.pt)");
  app.add_option("--features", features,
                 "feature CSV for the end-to-end run (default: a synthetic file of --csv-rows rows)");
  app.add_option("--eval-rows", eval_rows, "rows for the evaluation-only timing (default 200000)");
  app.add_option("--csv-rows", csv_rows, "rows of the synthetic CSV (default 50000)");
  app.add_option("--digits", digits, "significant digits of the synthetic values (default 9; 17 as Python's repr)")
      ->check(CLI::Range(1, 17));
  app.add_option("--repeats", repeats, "runs per measurement, best kept (default 3)");
  if (auto rc = rasr::cli::parse(app, "rasr-bench-heads", argc, argv)) return *rc;

  try {
    const fs::path model_path = model.empty() ? rasr::io::release_dir() / "distance_head_c.pt" : fs::path(model);
    auto t0 = Clock::now();
    const auto head = rasr::io::load_distance_head(model_path);
    const double load_s = seconds_since(t0);
    std::cout << fmt::format("head {} ({}, {} features), loaded in {:.3f} s\n", model_path.string(),
                             head.family(), head.input_dim(), load_s);
    std::cout << fmt::format("hardware threads: {}\n", std::thread::hardware_concurrency());
    std::cout << fmt::format("heads kernel on this CPU: {}\n", rasr::heads::kernel_report());

    const fs::path dir = fs::temp_directory_path() / ("rasr_bench_heads_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    fs::path csv = features;
    if (csv.empty()) {
      csv = dir / "features.csv";
      t0 = Clock::now();
      write_synthetic_csv(csv, head, csv_rows, digits);
      std::cout << fmt::format("synthetic CSV: {} rows, {:.1f} MB ({:.1f} s to write)\n", csv_rows,
                               static_cast<double>(fs::file_size(csv)) / 1e6, seconds_since(t0));
    }

    // Evaluation alone: the CSV's rows tiled to eval_rows.
    const auto table = rasr::io::read_feature_table(csv, head.feature_names());
    if (table.rows() == 0) throw rasr::InputError(csv.string() + ": no rows");
    rasr::heads::Matrix<float> x(static_cast<Eigen::Index>(eval_rows), head.input_dim());
    for (Eigen::Index r = 0; r < x.rows(); ++r) x.row(r) = table.values.row(r % table.rows());
    rasr::heads::Vector<float> out(x.rows());
    std::cout << "\nevaluation only (parse excluded), " << eval_rows
              << " rows; rows/s by wall time, and per CPU-second of the process:\n";
    const double n = static_cast<double>(eval_rows);
    for (auto kernel : {rasr::heads::Kernel::eigen, rasr::heads::Kernel::avx2_fma}) {
      rasr::heads::set_kernel(kernel);
      if (rasr::heads::active_kernel() != kernel) {
        std::cout << "  kernel " << rasr::heads::kernel_name(kernel) << ": not available on this CPU\n";
        continue;
      }
      for (unsigned threads : {1u, 2u}) {
        for (Eigen::Index block : {256, 512, 1024}) {
          Timing t;
          for (int k = 0; k < repeats; ++k) {
            t0 = Clock::now();
            const double c0 = process_cpu_seconds();
            head.predict(x, out.data(), threads, block);
            t.keep_best(seconds_since(t0), process_cpu_seconds() - c0);
          }
          std::cout << fmt::format("  kernel {:8s} threads {} block {:4d}: {:9.0f} rows/s wall, {:9.0f} rows/CPU-s\n",
                                   rasr::heads::kernel_name(kernel), threads, block, n / t.wall, n / t.cpu);
        }
      }
    }
    rasr::heads::set_kernel(rasr::heads::Kernel::automatic);
    std::cout << "  (automatic kernel: " << rasr::heads::kernel_report() << ")\n";

    std::cout << fmt::format("\nend to end (parse + evaluate + write), {}:\n", csv.string());
    {
      Timing t;
      std::size_t rows = 0;
      for (int k = 0; k < repeats; ++k) {
        t0 = Clock::now();
        const double c0 = process_cpu_seconds();
        const long f0 = minor_faults();
        rasr::io::FeatureTableReader reader({csv}, head.feature_names());
        rasr::io::RawFeatureBlock raw;
        rows = 0;
        while (reader.read_raw(2048, raw)) rows += raw.rows();
        t.keep_best(seconds_since(t0), process_cpu_seconds() - c0, minor_faults() - f0);
      }
      const double r = static_cast<double>(rows);
      std::cout << fmt::format("  read only (rows split, cells not converted), 1 thread: {:9.0f} rows/s wall, {:9.0f} "
                               "rows/CPU-s, {:.1f} MB/CPU-s, {} page faults\n",
                               r / t.wall, r / t.cpu, static_cast<double>(fs::file_size(csv)) / 1e6 / t.cpu, t.faults);
    }
    {
      Timing t;
      std::size_t rows = 0;
      for (int k = 0; k < repeats; ++k) {
        t0 = Clock::now();
        const double c0 = process_cpu_seconds();
        rasr::io::FeatureTableReader reader({csv}, head.feature_names());
        rasr::io::FeatureBlock block;
        rows = 0;
        while (reader.read(4096, block)) rows += static_cast<std::size_t>(block.rows());
        t.keep_best(seconds_since(t0), process_cpu_seconds() - c0);
      }
      const double r = static_cast<double>(rows);
      std::cout << fmt::format("  parse only, 1 thread: {:9.0f} rows/s wall, {:9.0f} rows/CPU-s ({} rows, {:.1f} MB/CPU-s)\n",
                               r / t.wall, r / t.cpu, rows, static_cast<double>(fs::file_size(csv)) / 1e6 / t.cpu);
    }
    for (unsigned threads : {1u, 2u}) {
      Timing t;
      std::uint64_t rows = 0;
      rasr::batch::HeadRunReport report;
      for (int k = 0; k < repeats; ++k) {
        rasr::batch::HeadRunOptions options;
        options.threads = threads;
        options.progress = false;
        t0 = Clock::now();
        const double c0 = process_cpu_seconds();
        const long f0 = minor_faults();
        report = rasr::batch::run_heads({head}, {csv}, dir / "out", options);
        t.keep_best(seconds_since(t0), process_cpu_seconds() - c0, minor_faults() - f0);
        rows = report.rows;
      }
      const double r = static_cast<double>(rows);
      std::cout << fmt::format(
          "  threads {}: {:9.0f} rows/s wall, {:9.0f} rows/CPU-s ({} rows, {} page faults; last run: read {:.3f} s, "
          "parse {:.3f} s, eval+write {:.3f} s)\n",
          threads, r / t.wall, r / t.cpu, rows, t.faults, report.read_seconds, report.parse_seconds,
          report.eval_seconds);
    }
    fs::remove_all(dir);
  } catch (const rasr::Error& e) {
    std::cerr << "rasr-bench-heads: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

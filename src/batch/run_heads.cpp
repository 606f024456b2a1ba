#include "rasr/batch/run_heads.hpp"

#include <algorithm>
#include <chrono>
#include <memory>
#include <set>
#include <unordered_map>

#include <fmt/format.h>

#include "rasr/error.hpp"
#include "rasr/io/csv_writer.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/progress.hpp"
#include "rasr/parallel.hpp"

namespace rasr::batch {
namespace fs = std::filesystem;
using namespace rasr::io;  // moved from io: the engine reads and writes through io throughout
using namespace rasr::heads;
using io::DistanceHead;  // the float head, not the template

namespace {

using Clock = std::chrono::steady_clock;

// How one head takes its inputs from the shared table columns.
struct HeadInput {
  std::vector<Index> columns;  // table column of each of the head's features
  bool leading = false;        // columns are 0..n-1: use the table's left block directly
};

// One table holding every head's features: the first head's order, then any others' extras.
std::vector<std::string> shared_columns(const std::vector<DistanceHead>& heads, std::vector<HeadInput>& inputs) {
  std::vector<std::string> table_names;
  std::unordered_map<std::string, Index> table_index;
  inputs.assign(heads.size(), HeadInput{});
  std::set<std::string> names;
  for (std::size_t h = 0; h < heads.size(); ++h) {
    if (!names.insert(heads[h].name()).second) {
      throw InvalidArgument(fmt::format("two heads are named '{}'; both would write {}", heads[h].name(),
                                        head_output_file(heads[h].name())));
    }
    for (const auto& name : heads[h].feature_names()) {
      auto [it, added] = table_index.emplace(name, static_cast<Index>(table_names.size()));
      if (added) table_names.push_back(name);
      inputs[h].columns.push_back(it->second);
    }
    inputs[h].leading = true;
    for (std::size_t j = 0; j < inputs[h].columns.size(); ++j) {
      if (inputs[h].columns[j] != static_cast<Index>(j)) inputs[h].leading = false;
    }
  }
  return table_names;
}

// What the stages of one run share: the heads and their columns, the reader, the outputs, and
// each worker's scratch. Workspaces outlive the chunks: fresh ones per call re-faulted their
// pages every chunk.
struct HeadRun {
  HeadRun(const std::vector<DistanceHead>& heads_, const std::vector<fs::path>& features, const fs::path& out_dir,
          const HeadRunOptions& options_)
      : heads(heads_),
        options(options_),
        reader(features, shared_columns(heads_, inputs)),
        threads(thread_count(options_.threads)),
        eval_block(std::max<std::size_t>(1, options_.block_rows)),
        chunk(eval_block * threads),
        workspaces(threads),
        gathered(threads),
        preds(heads_.size()),
        thread_parse(threads),
        thread_eval(threads) {
    std::vector<std::string> columns = reader.metadata_columns();
    columns.push_back("range_pred");
    const std::string header = csv_header(columns, LineEnd::crlf);
    for (const auto& head : heads) {
      outputs.push_back(std::make_unique<CsvFile>(out_dir / head_output_file(head.name())));
      outputs.back()->write(header);
    }
  }

  const std::vector<DistanceHead>& heads;
  const HeadRunOptions& options;
  std::vector<HeadInput> inputs;  // before reader: shared_columns() fills it
  FeatureTableReader reader;
  const unsigned threads;
  const std::size_t eval_block, chunk;
  std::vector<std::unique_ptr<CsvFile>> outputs;
  std::vector<rasr::heads::Workspace<float>> workspaces;
  std::vector<Matrix<float>> gathered;
  std::vector<Vector<float>> preds;  // per head, the chunk's predictions
  std::vector<double> thread_parse, thread_eval;
  double read_seconds = 0;
  std::string text;
  HeadRunReport report;
};

// Stage 1: the next chunk as text. Reading and splitting the CSV is sequential (one thread,
// ahead of the others).
bool read_chunk(HeadRun& run, RawFeatureBlock& raw) {
  const auto t0 = Clock::now();
  std::size_t want = run.chunk;
  if (run.options.limit) {
    const std::uint64_t left = run.options.limit - std::min(run.options.limit, run.reader.rows_read());
    want = static_cast<std::size_t>(std::min<std::uint64_t>(want, left));
  }
  const bool got = want > 0 && run.reader.read_raw(want, raw);
  run.read_seconds += seconds_since(t0);
  return got;
}

// Stage 2: each worker converts a block of rows to numbers and evaluates every head on it while
// the numbers are in cache. The blocks are predict()'s (eval_block rows from the chunk's
// start), so the results are the same bits.
void evaluate_chunk(HeadRun& run, RawFeatureBlock& raw, FeatureBlock& block) {
  raw.prepare(block);
  const std::size_t rows = raw.rows();
  for (auto& p : run.preds) p.resize(static_cast<Index>(rows));
  const std::size_t blocks = (rows + run.eval_block - 1) / run.eval_block;
  parallel_for(blocks, run.threads, [&](std::size_t b, unsigned t) {
    const std::size_t r0 = b * run.eval_block, n = std::min(run.eval_block, rows - r0);
    const auto t0 = Clock::now();
    raw.convert(r0, r0 + n, block);
    const auto t1 = Clock::now();
    const auto values = block.values.middleRows(static_cast<Index>(r0), static_cast<Index>(n));
    for (std::size_t h = 0; h < run.heads.size(); ++h) {
      float* out = run.preds[h].data() + r0;
      if (run.inputs[h].leading) {
        run.heads[h].predict_block(values.leftCols(run.heads[h].input_dim()), out, run.workspaces[t]);
      } else {
        run.gathered[t] = values(Eigen::all, run.inputs[h].columns);
        run.heads[h].predict_block(run.gathered[t], out, run.workspaces[t]);
      }
    }
    run.thread_parse[t] += std::chrono::duration<double>(t1 - t0).count();
    run.thread_eval[t] += seconds_since(t1);
  });
}

// Stage 3: the chunk's rows appended to every head's file.
void write_chunk(HeadRun& run, const FeatureBlock& block) {
  const auto t0 = Clock::now();
  const auto& meta = run.reader.metadata_columns();
  const Index rows = block.rows();
  for (std::size_t h = 0; h < run.heads.size(); ++h) {
    run.text.clear();
    for (Index r = 0; r < rows; ++r) {
      CsvLine<std::string> line(run.text, LineEnd::crlf);
      for (std::size_t m = 0; m < meta.size(); ++m) line.text(block.meta(r, m));
      line.fixed(static_cast<double>(run.preds[h][r]), 6).end();
    }
    run.outputs[h]->write(run.text);
  }
  run.report.eval_seconds += seconds_since(t0);
  run.report.rows += static_cast<std::uint64_t>(rows);
}

// Rows are estimated from the bytes the first chunk took.
std::unique_ptr<Progress> start_progress(const HeadRun& run) {
  const double per_row =
      static_cast<double>(run.reader.bytes_read()) / std::max<double>(1, static_cast<double>(run.reader.rows_read()));
  std::uint64_t total = static_cast<std::uint64_t>(static_cast<double>(run.reader.total_bytes()) / per_row + 0.5);
  if (run.options.limit) total = std::min(total, run.options.limit);
  return std::make_unique<Progress>("rasr-heads", total, "rows", run.options.log);
}

}  // namespace

HeadRunReport run_heads(const std::vector<DistanceHead>& heads, const std::vector<fs::path>& features,
                        const fs::path& out_dir, const HeadRunOptions& options) {
  const auto start = Clock::now();
  if (heads.empty()) throw InvalidArgument("batch::run_heads: no heads given");
  if (features.empty()) throw InvalidArgument("batch::run_heads: no feature files given");
  HeadRun run(heads, features, out_dir, options);
  std::unique_ptr<Progress> progress;
  RawFeatureBlock raw_current, raw_next;
  FeatureBlock current;
  bool have = read_chunk(run, raw_current);
  while (have) {
    if (!progress && options.progress) progress = start_progress(run);
    // The next chunk is read while this one is converted and evaluated: reading is sequential,
    // so it overlaps both (on one thread, one after the other).
    parallel_for(2, run.threads >= 2 ? 2 : 1, [&](std::size_t task, unsigned) {
      if (task == 0) evaluate_chunk(run, raw_current, current);
      else have = read_chunk(run, raw_next);
    });
    write_chunk(run, current);
    if (progress) progress->update(run.report.rows);
    std::swap(raw_current, raw_next);
  }
  for (auto& out : run.outputs) {
    out->commit();
    run.report.outputs.push_back(out->path());
  }
  if (progress) progress->finish();
  HeadRunReport report = std::move(run.report);
  report.read_seconds = run.read_seconds;
  report.parse_seconds = run.thread_parse[0];
  report.eval_seconds += run.thread_eval[0];
  report.seconds = seconds_since(start);
  return report;
}

}  // namespace rasr::batch

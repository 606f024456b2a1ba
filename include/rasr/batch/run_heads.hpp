#pragma once
// The distance heads run over feature tables (rasr-heads, rasr-pairuav's heads stage): the table
// read in chunks, every head evaluated on each chunk while it is in cache, the next chunk read
// meanwhile.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "rasr/io/head_files.hpp"
#include "rasr/log.hpp"

namespace rasr::batch {

// Running heads over feature CSVs into distance_head_<name>.csv files (metadata columns kept,
// range_pred %.6f, CRLF line ends as Python's csv module writes them): what rasr-calibrate reads.
struct HeadRunOptions {
  unsigned threads = 0;          // evaluation threads (0: one per core); >= 2 also parses ahead
  std::size_t block_rows = 1024; // rows per block (one block per thread at a time)
  std::uint64_t limit = 0;       // stop after this many rows (0: all)
  bool progress = true;          // rate/ETA lines to `log`
  LogSink log;                   // empty: rasr::io::log_sink(), the process default
};

struct HeadRunReport {
  std::uint64_t rows = 0;
  double seconds = 0;       // wall time, reading to committed outputs
  double read_seconds = 0;   // reading and splitting CSV rows (ahead, overlapping the rest, when threads >= 2)
  double parse_seconds = 0;  // converting cells to numbers (spread over the threads; the first thread's share)
  double eval_seconds = 0;   // evaluating heads (the first thread's share), formatting and writing their rows
  std::vector<std::filesystem::path> outputs;
};

// Streams `features` (read as one table, in order) through every head, writing
// out_dir/distance_head_<name>.csv for each. Outputs appear only when all rows succeeded.
HeadRunReport run_heads(const std::vector<io::DistanceHead>& heads,
                        const std::vector<std::filesystem::path>& features,
                        const std::filesystem::path& out_dir, const HeadRunOptions& options = {});

}  // namespace rasr::batch

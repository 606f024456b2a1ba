#pragma once
// Distance-head checkpoints: torch.save files of the released RASR heads (and the from-scratch
// public MLP) turned into rasr::heads::DistanceHead evaluators. The family is recognised from
// the state-dict keys as the reference does, and every size is read from the weights; a missing
// or misshapen tensor is a rasr::ConfigError naming the file and the key path.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/heads.hpp"
#include "rasr/log.hpp"
#include "rasr/formats/checkpoint.hpp"

namespace rasr::io {

using DistanceHead = rasr::heads::DistanceHead<float>;

// Builds the head held by a loaded checkpoint; `name` labels it in messages and outputs.
//  - "feature_mean" (from-scratch layout) or network.* keys: PublicMlpHead
//  - distance_bucket.weight: HierarchicalBucketResidualHead
//  - out.weight: BucketHybridHead (centres from "bucket_centers")
//  - otherwise: DirectResidualRegressionHead (head.weight)
// Every state-dict key must be used (the reference loads strictly), and sizes given in "args"
// must agree with the weights.
DistanceHead distance_head_from_checkpoint(const formats::Value& checkpoint, const std::string& name);

// load_torch_checkpoint + distance_head_from_checkpoint, named head_name(path).
DistanceHead load_distance_head(const std::filesystem::path& path);

// "distance_head_c.pt" -> "c", "hierarchical.pt" -> "hierarchical".
std::string head_name(const std::filesystem::path& checkpoint);
// "c" -> "distance_head_c.csv": the file rasr-calibrate reads.
std::string head_output_file(const std::string& name);

// The head checkpoints of a models directory: its distance_head_*.pt files, or when there are
// none all *.pt files, sorted by name. Throws rasr::ConfigError when it holds neither.
std::vector<std::filesystem::path> resolve_head_files(const std::filesystem::path& dir);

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
HeadRunReport run_heads(const std::vector<DistanceHead>& heads,
                        const std::vector<std::filesystem::path>& features,
                        const std::filesystem::path& out_dir, const HeadRunOptions& options = {});

}  // namespace rasr::io

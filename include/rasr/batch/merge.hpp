#pragma once
// Merging the shards of a split job (rasr-merge): feature tables and heading_predictions.csv
// files written by `rasr-pairuav --stage extract --num-shards K --shard-id I` (or rasr-extract)
// joined into the table one process would have written.
//
// - Shards may be given in any order: they are ordered by their first manifest_index, not by
//   name (a shell glob puts shard_10 before shard_2). Shards without rows are allowed.
// - Every shard must have the same header line, byte for byte.
// - manifest_index must run 0, 1, ..., N-1 over the merged rows: a gap, a duplicate or a row out
//   of order is a rasr::InputError naming the shard file and its row and line.
// - A shard whose last line has no line end (a torn file: the writer was killed) or whose row has
//   another number of fields than the header is rejected, as is a ".partial" file.
// - The set must be complete: each shard's identity ("<shard>.shard.json", rasr/io/shard_identity.hpp,
//   written by sharded extraction) must name the same split (shard count, pair count, pair-list
//   digest), every shard id 0..K-1 must be there once, and each shard must hold the rows its
//   identity counts. A missing, duplicate or foreign shard is refused naming it. Shards without
//   identities merge only with expected_rows (the split's pair count) given.
// - Rows are copied byte for byte (line ends included), so the merged table is identical to
//   the single-process table; it is written to a temporary name and renamed.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "rasr/log.hpp"

namespace rasr::batch {

struct MergeOptions {
  // When set, N must equal it; needed for shards without identities (else their count is the check).
  std::optional<std::size_t> expected_rows;
  bool progress = true;                      // bytes and rate lines to `log` (rasr::io::Progress)
  LogSink log;                               // empty: rasr::io::log_sink(), the process default
};

struct MergeReport {
  std::size_t rows = 0;
  std::size_t shards = 0;
  std::size_t invalid_rows = 0;  // rows whose is_valid is not true (tables with that column)
  std::uint64_t bytes = 0;       // size of the merged file
  std::size_t num_shards = 0;    // from the shards' identities (0: merged without)
  std::string pair_list_sha256;  // likewise
  std::vector<std::filesystem::path> order;  // the shards in merged order
  double seconds = 0;
};

// Throws rasr::InputError (naming the shard, row and line) for any of the problems above; on an
// error `out` is neither created nor replaced.
MergeReport merge_shards(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out,
                         const MergeOptions& options = {});

}  // namespace rasr::batch

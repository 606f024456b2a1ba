#pragma once
// The bounds every input file is held to, in one place (docs/reliability.md, "Limits"): what a file says
// about its own depth, sizes and counts is checked against these before rasr recurses, allocates
// or reads on its word.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rasr::formats {

// Nesting of every structured input (JSON configs, manifests, shard identities, safetensors
// headers, pickles, Python literals): enforced while parsing, so nothing after a parse recurses
// deeper. rasr's own files nest at most 5 levels.
inline constexpr std::size_t kMaxNestingDepth = 256;

// A JSON document read whole (configs, manifests, identities, pair labels): the largest rasr
// writes (a ridge heading model) is under 1 MiB.
inline constexpr std::uint64_t kMaxJsonBytes = std::uint64_t{64} << 20;

// A safetensors header, as the format's reference implementation allows.
inline constexpr std::uint64_t kMaxSafetensorsHeaderBytes = 100'000'000;

// One CSV record (a header or a row): a feature table's row is about 10 KB.
inline constexpr std::size_t kMaxCsvRecordBytes = std::size_t{16} << 20;

// A shard identity's shard count: a split of 2.8 million pairs in shards of one pair still fits.
inline constexpr long long kMaxShards = 10'000'000;

// Error messages that list problems name this many, then say how many more there are.
inline constexpr std::size_t kMaxListedErrors = 10;

// "a, b, c" of the first kMaxListedErrors items, then ", and N more": a list of two million
// problems stays one readable line. `total` counts all the items (items may hold only the first).
inline std::string capped_list(const std::vector<std::string>& items, std::size_t total) {
  std::string out;
  const std::size_t shown = items.size() < kMaxListedErrors ? items.size() : kMaxListedErrors;
  for (std::size_t i = 0; i < shown; ++i) out += (i ? ", " : "") + items[i];
  if (total > shown) out += (shown ? ", and " : "") + std::to_string(total - shown) + " more";
  return out;
}

}  // namespace rasr::formats

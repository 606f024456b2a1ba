// A shard identity file (<table>.shard.json), as rasr-merge reads it beside each shard. What it
// accepts must hold the documented bounds: a shard count within the limit, an id below it, a
// shard's rows within the split's, a hex digest.
#include "fuzz_common.hpp"
#include "rasr/formats/limits.hpp"
#include "rasr/formats/sha256.hpp"
#include "rasr/io/shard_identity.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  rasr::fuzz::scratch_file("shard.csv.shard.json", data, size);
  rasr::fuzz::expect_rasr_errors_only([&] {
    const auto id = rasr::io::read_shard_identity(rasr::fuzz::scratch_dir() / "shard.csv");
    if (!id) __builtin_trap();  // the file is there
    if (id->num_shards < 1 || id->num_shards > rasr::formats::kMaxShards) __builtin_trap();
    if (id->shard_id < 0 || id->shard_id >= id->num_shards) __builtin_trap();
    if (id->shard_rows > id->total_pairs) __builtin_trap();
    if (!rasr::formats::is_sha256_hex(id->pair_list_sha256)) __builtin_trap();
  });
  return 0;
}

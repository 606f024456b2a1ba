#pragma once
// The identity of an extraction shard, so that rasr-merge can prove a shard set complete
// without being told the split's size. Sharded extraction (rasr-extract / rasr-pairuav
// --num-shards K --shard-id I) writes it beside each table it produces, as
// "<table>.shard.json":
//   {"num_shards": K, "shard_id": I, "total_pairs": T, "shard_rows": n,
//    "pair_list_sha256": "<64 hex digits>"}
// T is the split's pair count, n the rows this shard holds, and pair_list_sha256 the SHA-256 of
// the split's pair list (PairListDigest): shards of one split agree on K, T and the digest; a
// shard of another split, manifest or shard count does not.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "rasr/formats/sha256.hpp"

namespace rasr::io {

struct ShardIdentity {
  long long num_shards = 1, shard_id = 0;
  std::size_t total_pairs = 0;  // in the whole split
  std::size_t shard_rows = 0;   // in this shard
  std::string pair_list_sha256;
};

// The digest of a pair list: one line "manifest_index\tscene_id\tpair_id\tjson_rel_path\n" per
// pair, in manifest order. These four identify a pair whether it comes from a manifest or the
// JSON walk, so both give the same digest for the same split.
class PairListDigest {
 public:
  void add(std::size_t manifest_index, std::string_view scene_id, std::string_view pair_id,
           std::string_view json_rel_path);
  std::string hex() { return sha256_.hex(); }

 private:
  formats::Sha256 sha256_;
  std::string line_;
};

std::filesystem::path shard_identity_path(const std::filesystem::path& table);

// Written atomically.
void write_shard_identity(const std::filesystem::path& table, const ShardIdentity& identity);

// The identity beside `table`, or none when there is no "<table>.shard.json". Throws
// rasr::InputError naming the file when it is there but not a shard identity.
std::optional<ShardIdentity> read_shard_identity(const std::filesystem::path& table);

}  // namespace rasr::io

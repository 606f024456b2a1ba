#include "rasr/io/shard_identity.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/atomic_file.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"
#include "rasr/formats/limits.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

void PairListDigest::add(std::size_t manifest_index, std::string_view scene_id, std::string_view pair_id,
                         std::string_view json_rel_path) {
  line_ = fmt::format("{}\t{}\t{}\t{}\n", manifest_index, scene_id, pair_id, json_rel_path);
  sha256_.update(line_);
}

fs::path shard_identity_path(const fs::path& table) {
  fs::path p = table;
  p += ".shard.json";
  return p;
}

void write_shard_identity(const fs::path& table, const ShardIdentity& identity) {
  const nlohmann::ordered_json j = {{"num_shards", identity.num_shards},
                                    {"shard_id", identity.shard_id},
                                    {"total_pairs", identity.total_pairs},
                                    {"shard_rows", identity.shard_rows},
                                    {"pair_list_sha256", identity.pair_list_sha256}};
  formats::write_file_atomically(shard_identity_path(table), j.dump(2) + "\n");
}

std::optional<ShardIdentity> read_shard_identity(const fs::path& table) {
  const fs::path path = shard_identity_path(table);
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  const nlohmann::json j =
      formats::parse_json<InputError>(formats::read_input_file(path, formats::kMaxJsonBytes), path.string());
  if (!j.is_object()) throw InputError(path.string() + ": not a JSON object (a shard identity)");
  auto number = [&](const char* key) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_number_integer() || it->get<long long>() < 0) {
      throw InputError(fmt::format("{}: key \"{}\" missing or not a non-negative whole number", path.string(), key));
    }
    return it->get<long long>();
  };
  ShardIdentity id;
  id.num_shards = number("num_shards");
  id.shard_id = number("shard_id");
  id.total_pairs = static_cast<std::size_t>(number("total_pairs"));
  id.shard_rows = static_cast<std::size_t>(number("shard_rows"));
  const auto digest = j.find("pair_list_sha256");
  if (digest == j.end() || !digest->is_string() || !formats::is_sha256_hex(digest->get<std::string>())) {
    throw InputError(path.string() + ": key \"pair_list_sha256\" missing or not 64 hex digits");
  }
  id.pair_list_sha256 = digest->get<std::string>();
  if (id.num_shards < 1 || id.num_shards > formats::kMaxShards) {
    throw InputError(fmt::format("{}: num_shards {} is not from 1 to {}", path.string(), id.num_shards,
                                 formats::kMaxShards));
  }
  if (id.shard_id >= id.num_shards) {
    throw InputError(fmt::format("{}: shard_id {} is not below num_shards {}", path.string(), id.shard_id,
                                 id.num_shards));
  }
  if (id.shard_rows > id.total_pairs) {
    throw InputError(fmt::format("{}: shard_rows {} is more than total_pairs {}", path.string(), id.shard_rows,
                                 id.total_pairs));
  }
  return id;
}

}  // namespace rasr::io

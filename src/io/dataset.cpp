#include "rasr/io/dataset.hpp"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unordered_map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "rasr/error.hpp"
#include "rasr/formats/input_file.hpp"
#include "rasr/formats/json.hpp"

namespace rasr::io {
namespace fs = std::filesystem;

DatasetLayout find_layout(const fs::path& data_root, const std::string& split,
                          const std::optional<fs::path>& image_root) {
  const fs::path candidates[] = {data_root / "PairUAV" / split, data_root / "pairUAV" / split,
                                 data_root / split};
  std::error_code ec;
  for (const fs::path& c : candidates) {
    if (!fs::is_directory(c, ec)) continue;
    DatasetLayout layout;
    layout.split_root = c;
    layout.image_root = image_root ? *image_root : c.parent_path() / (split + "_tour");
    if (!fs::is_directory(layout.image_root, ec))
      throw InputError("image folder " + layout.image_root.string() + " for split '" +
                       split + "' does not exist (pass --image-root)");
    return layout;
  }
  std::string tried;
  for (const fs::path& c : candidates) tried += " " + c.string();
  throw InputError("no '" + split + "' folder of pair JSONs under " + data_root.string() +
                   "; tried:" + tried);
}

namespace {

// The digits of a name as a number, compared without overflow: the reference concatenates every
// digit and parses it, or uses 10**12 when there is none.
std::string digits_key(const std::string& name) {
  std::string digits;
  for (char c : name)
    if (c >= '0' && c <= '9') digits += c;
  if (digits.empty()) return "1000000000000";
  const std::size_t nz = digits.find_first_not_of('0');
  return nz == std::string::npos ? "0" : digits.substr(nz);
}

int compare_numbers(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return a.size() < b.size() ? -1 : 1;
  return a.compare(b);
}

int sign(int v) { return (v > 0) - (v < 0); }

// The reference's sort key of a relative JSON path, built once per file.
struct OrderKey {
  std::string scene, scene_number, stem, stem_number, name, rel;
  // `top_scene` names the scene of files directly in the split folder (the folder's own name).
  explicit OrderKey(const fs::path& p, const std::string& top_scene = "")
      : scene(p.has_parent_path() ? p.parent_path().filename().string() : top_scene),
        scene_number(digits_key(scene)),
        stem(p.stem().string()),
        stem_number(digits_key(stem)),
        name(p.filename().string()),
        rel(p.generic_string()) {}
};

bool key_less(const OrderKey& a, const OrderKey& b) {
  if (int c = sign(a.scene.compare(b.scene))) return c < 0;
  if (int c = compare_numbers(a.scene_number, b.scene_number)) return c < 0;
  if (int c = sign(a.stem.compare(b.stem))) return c < 0;
  if (int c = compare_numbers(a.stem_number, b.stem_number)) return c < 0;
  if (int c = sign(a.name.compare(b.name))) return c < 0;
  return a.rel < b.rel;  // same names in different folders: a fixed order
}

}  // namespace

bool pair_order_less(const fs::path& a, const fs::path& b) { return key_less(OrderKey(a), OrderKey(b)); }

std::vector<PairFile> list_pairs(const fs::path& split_root) {
  std::vector<fs::path> rel;
  std::error_code ec;
  // Like the reference's rglob, symlinked folders are not entered.
  fs::recursive_directory_iterator it(split_root, ec);
  if (ec) throw IoError(split_root, ec.value(), "cannot list");
  for (const fs::recursive_directory_iterator end; it != end; it.increment(ec)) {
    if (ec) throw IoError(split_root, ec.value(), "cannot list");
    const fs::path& p = it->path();
    if (p.extension() == ".json" && !it->is_directory(ec)) rel.push_back(p.lexically_relative(split_root));
  }
  std::vector<OrderKey> keys;
  keys.reserve(rel.size());
  // The split folder's own name, also for "train/" or "." spellings.
  const std::string top_scene = fs::weakly_canonical(split_root, ec).filename().string();
  for (const fs::path& p : rel) keys.emplace_back(p, top_scene);
  std::vector<std::size_t> order(rel.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key_less(keys[a], keys[b]); });
  std::vector<fs::path> sorted(rel.size());
  for (std::size_t i = 0; i < order.size(); ++i) sorted[i] = std::move(rel[order[i]]);
  rel = std::move(sorted);
  keys.clear();
  std::vector<PairFile> out(rel.size());
  for (std::size_t i = 0; i < rel.size(); ++i) {
    PairFile& f = out[i];
    f.manifest_index = i;
    f.json_path = split_root / rel[i];
    f.json_rel_path = rel[i].generic_string();
    f.pair_id = rel[i].stem().string();
    // A JSON directly in the split folder belongs to the split folder's "scene".
    f.scene_id = rel[i].has_parent_path() ? rel[i].parent_path().filename().string() : top_scene;
  }
  return out;
}

namespace {

std::string json_text(const nlohmann::json& v) {
  return v.is_string() ? v.get<std::string>() : v.dump();
}

// float(payload.get(key, nan)): a number, or a string Python's float() accepts.
double json_number(const nlohmann::json& payload, const char* key, const fs::path& path) {
  const auto it = payload.find(key);
  if (it == payload.end() || it->is_null()) return std::numeric_limits<double>::quiet_NaN();
  auto finite = [&](double v) {
    // A label of inf or nan would pass into the tables as if it were a measurement.
    if (!std::isfinite(v)) throw InputError(path.string() + ": key '" + key + "' is not finite (" + it->dump() + ")");
    return v;
  };
  if (it->is_number()) return finite(it->get<double>());
  if (it->is_string()) {
    const std::string s = it->get<std::string>();
    const std::size_t a = s.find_first_not_of(" \t\r\n"), b = s.find_last_not_of(" \t\r\n");
    if (a != std::string::npos) {
      std::string t = s.substr(a, b - a + 1);
      if (!t.empty() && t[0] == '+') t.erase(0, 1);
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (!t.empty() && end == t.c_str() + t.size()) return finite(v);
    }
  }
  throw InputError(path.string() + ": key '" + key + "' is not a number (" + formats::json_excerpt(*it) + ")");
}

}  // namespace

PairLabels read_pair_json(const fs::path& json_path) {
  return parse_pair_json(formats::read_input_file(json_path, formats::kMaxJsonBytes), json_path);
}

PairLabels parse_pair_json(std::string_view text, const fs::path& json_path) {
  const nlohmann::json payload = formats::parse_json<InputError>(text, json_path.string() + ": not valid JSON");
  if (!payload.is_object()) throw InputError(json_path.string() + " is not a JSON object");
  PairLabels labels;
  for (const char* key : {"image_a", "image_b"}) {
    const auto it = payload.find(key);
    if (it == payload.end())
      throw InputError(json_path.string() + ": missing key '" + key + "'");
    (std::strcmp(key, "image_a") == 0 ? labels.image_a : labels.image_b) = json_text(*it);
  }
  labels.heading_num = json_number(payload, "heading_num", json_path);
  labels.range_num = json_number(payload, "range_num", json_path);
  return labels;
}

std::optional<fs::path> resolve_image(const fs::path& image_root, const std::string& reference) {
  if (reference.empty()) return std::nullopt;
  std::string normalised = reference;
  std::replace(normalised.begin(), normalised.end(), '\\', '/');
  const fs::path rel(normalised);
  std::vector<fs::path> candidates = {image_root / rel, image_root / rel.filename()};
  for (const char* ext : {".jpeg", ".jpg", ".png", ".webp"}) {
    const std::string name = rel.stem().string() + ext;
    candidates.push_back(image_root / rel.parent_path() / name);
    candidates.push_back(image_root / name);
  }
  std::error_code ec;
  for (const fs::path& c : candidates)
    if (fs::exists(c, ec) && !fs::is_directory(c, ec)) return fs::weakly_canonical(c, ec);
  return std::nullopt;
}

fs::path require_image(const fs::path& image_root, const std::string& reference) {
  if (auto p = resolve_image(image_root, reference)) return *p;
  throw InputError("could not resolve image " + reference + " under " + image_root.string());
}

ShardRange shard_range(std::size_t total, long long shard_id, long long num_shards) {
  if (num_shards <= 0)
    throw InvalidArgument("--num-shards must be positive, got " + std::to_string(num_shards));
  if (shard_id < 0 || shard_id >= num_shards)
    throw InvalidArgument("--shard-id must be in [0, " + std::to_string(num_shards) +
                          "), got " + std::to_string(shard_id));
  const auto n = static_cast<unsigned long long>(num_shards);
  const auto id = static_cast<unsigned long long>(shard_id);
  return {static_cast<std::size_t>(total * id / n), static_cast<std::size_t>(total * (id + 1) / n)};
}

std::vector<std::size_t> scene_shard_rows(const std::vector<std::string>& scene_of_row, long long shard_id,
                                          long long num_shards) {
  shard_range(0, shard_id, num_shards);  // validates the id and count
  std::unordered_map<std::string, std::size_t> scene_index;
  std::vector<std::size_t> row_scene(scene_of_row.size()), scene_rows;
  for (std::size_t i = 0; i < scene_of_row.size(); ++i) {
    const auto [it, fresh] = scene_index.emplace(scene_of_row[i], scene_rows.size());
    if (fresh) scene_rows.push_back(0);
    row_scene[i] = it->second;
    ++scene_rows[it->second];
  }
  // Twice the midpoint, in rows: integers throughout, so the rule is exact.
  const auto total = static_cast<unsigned __int128>(scene_of_row.size());
  std::vector<char> mine(scene_rows.size());
  std::size_t before = 0;
  for (std::size_t s = 0; s < scene_rows.size(); ++s) {
    const unsigned __int128 twice_mid = 2 * static_cast<unsigned __int128>(before) + scene_rows[s];
    const auto shard = static_cast<long long>(twice_mid * static_cast<unsigned long long>(num_shards) / (2 * total));
    mine[s] = std::min(shard, num_shards - 1) == shard_id;
    before += scene_rows[s];
  }
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < row_scene.size(); ++i)
    if (mine[row_scene[i]]) rows.push_back(i);
  return rows;
}

}  // namespace rasr::io

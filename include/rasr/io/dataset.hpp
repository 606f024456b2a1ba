#pragma once
// The PairUAV dataset layout: the pair walk, labels, images and shards. (The feature table that
// rasr-extract writes: io/feature_table.hpp; Python float text: io/format.hpp.)
//
// Layout: <data-root>/<split>/<scene>/<pair>.json (also under PairUAV/ or pairUAV/), each JSON
// holding image_a, image_b, heading_num, range_num; images under <split>_tour/ beside the split
// folder. Pairs are taken in the reference's order (data_processing/02_build_pairs.py): sorted by
// (scene folder name, its digits as a number, file stem, its digits as a number, file name), with
// names compared as strings first, so the numeric parts only break ties; remaining ties (the same
// names in different folders) by relative path. manifest_index is the position in that order.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rasr/io/csv.hpp"  // csv_field
#include "rasr/io/pair_table.hpp"

namespace rasr::io {

struct DatasetLayout {
  std::filesystem::path split_root;  // the folder of scene folders with the pair JSONs
  std::filesystem::path image_root;  // <split>_tour beside it
};

// Finds <root>/PairUAV/<split>, <root>/pairUAV/<split> or <root>/<split> (first that exists), and
// its image folder (`image_root` when given, else <split>_tour beside the split folder). Throws
// rasr::InputError listing the places tried.
DatasetLayout find_layout(const std::filesystem::path& data_root, const std::string& split,
                          const std::optional<std::filesystem::path>& image_root = std::nullopt);

// One pair file, in walking order.
struct PairFile {
  std::size_t manifest_index = 0;
  std::string scene_id;       // the JSON's folder name
  std::string pair_id;        // the JSON's file stem
  std::string json_rel_path;  // relative to the split folder, '/'-separated
  std::filesystem::path json_path;
};

// The reference's ordering of two pair files given by their paths relative to the split folder.
bool pair_order_less(const std::filesystem::path& a, const std::filesystem::path& b);

// Every *.json below `split_root` (any depth) in the reference order. Throws rasr::InputError
// naming the folder when it cannot be listed.
std::vector<PairFile> list_pairs(const std::filesystem::path& split_root);

// A pair JSON's contents. heading_num and range_num are NaN when absent.
struct PairLabels {
  std::string image_a, image_b;
  double heading_num = std::numeric_limits<double>::quiet_NaN();
  double range_num = std::numeric_limits<double>::quiet_NaN();
};

// Parses a pair JSON. Throws rasr::InputError naming the file (and the key) when it cannot be
// read, is not valid JSON, lacks image_a/image_b, or has a non-numeric heading_num/range_num.
// Non-finite labels (the strings "inf" or "nan") are errors too.
PairLabels read_pair_json(const std::filesystem::path& json_path);
// The same for text already read; `json_path` names it in messages.
PairLabels parse_pair_json(std::string_view text, const std::filesystem::path& json_path);

// Resolves an image reference as the reference does: <root>/<rel>, then <root>/<name>, then the
// same stem with .jpeg, .jpg, .png or .webp beside <rel> and directly under <root>. Backslashes
// count as '/'. Returns nullopt when nothing exists.
std::optional<std::filesystem::path> resolve_image(const std::filesystem::path& image_root,
                                                   const std::string& reference);
// As resolve_image, but throws rasr::InputError "could not resolve image X under DIR".
std::filesystem::path require_image(const std::filesystem::path& image_root,
                                    const std::string& reference);

// Rows [begin, end) of shard `shard_id` of `num_shards` over `total` rows (contiguous, sizes
// differing by at most one). Throws rasr::InvalidArgument for a bad shard id or count.
struct ShardRange {
  std::size_t begin = 0, end = 0;
};
ShardRange shard_range(std::size_t total, long long shard_id, long long num_shards);

// The rows of shard `shard_id` of `num_shards` when shards keep each scene whole (what
// rasr-extract does): scenes are taken in order of first appearance, and scene s, holding n_s
// rows of which c_s come before it, goes to shard floor((c_s + n_s / 2) * num_shards / total),
// the shard whose equal share of rows holds the scene's midpoint. Shards are contiguous runs of
// scenes, balanced by pair count; a scene larger than a share leaves a neighbouring shard
// smaller or empty, and with more shards than scenes some shards are empty. A pure function of
// the scene column: returns the shard's row positions (0-based, ascending). Throws
// rasr::InvalidArgument for a bad shard id or count.
std::vector<std::size_t> scene_shard_rows(const std::vector<std::string>& scene_of_row, long long shard_id,
                                          long long num_shards);

// ---------------------------------------------------------------------------------------------
}  // namespace rasr::io

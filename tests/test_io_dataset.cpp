// PairUAV layout walking (reference order, image resolution, JSON errors), sharding, and the
// feature table writer (Python-compatible numbers, block flushing, resume).
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/dataset.hpp"

namespace fs = std::filesystem;
using namespace rasr::io;

namespace {

// Named after the test file, as before: rasr_test_dataset_<name>_<pid>.
struct TempDir : rasr_test::ScratchFolder {
  explicit TempDir(const std::string& name) : ScratchFolder("dataset_" + name) {}
};

using rasr_test::write;

using rasr_test::read;

}  // namespace

TEST_CASE("pairs are walked in the reference order", "[dataset]") {
  TempDir t("order");
  const fs::path split = t.path / "train";
  // Names compare as strings first ("10" < "9"); digits only break exact-name ties.
  for (const char* rel : {"9/0002.json", "9/0010.json", "10/0001.json", "9/a.json", "10/0001.txt",
                          "scene_2/p1.json", "scene_10/p1.json", "9/nested/0001.json", "top.json"})
    write(split / rel, "{}");
  const auto pairs = list_pairs(split);
  std::vector<std::string> order;
  for (const auto& p : pairs) order.push_back(p.json_rel_path);
  CHECK(order == std::vector<std::string>{"10/0001.json", "9/0002.json", "9/0010.json", "9/a.json",
                                          "9/nested/0001.json", "scene_10/p1.json", "scene_2/p1.json",
                                          "top.json"});
  // A JSON directly in the split folder belongs to a scene named like the folder ("train").
  CHECK(pairs[7].scene_id == "train");
  // Only the folder name counts as the scene: 9/nested/0001.json is in scene "nested".
  CHECK(pairs[4].scene_id == "nested");
  CHECK(pairs[4].pair_id == "0001");
  CHECK(pairs[0].manifest_index == 0);
  CHECK(pairs[6].manifest_index == 6);
  CHECK(pairs[1].json_path == split / "9" / "0002.json");

  // The numeric keys: same names never differ, so check the comparator on digit ties directly.
  CHECK(pair_order_less("a/x.json", "b/x.json"));
  CHECK_FALSE(pair_order_less("b/x.json", "a/x.json"));
  CHECK(pair_order_less("s/p01.json", "s/p1.json"));  // '0' < '1' as strings, before numbers
  CHECK_FALSE(pair_order_less("s/p1.json", "s/p1.json"));
}

TEST_CASE("layout: split folders and their _tour image folders", "[dataset]") {
  TempDir t("layout");
  fs::create_directories(t.path / "PairUAV" / "test");
  fs::create_directories(t.path / "PairUAV" / "test_tour");
  auto layout = find_layout(t.path, "test");
  CHECK(layout.split_root == t.path / "PairUAV" / "test");
  CHECK(layout.image_root == t.path / "PairUAV" / "test_tour");
  CHECK_THROWS_WITH(find_layout(t.path, "train"),
                    Catch::Contains("train") && Catch::Contains((t.path / "train").string()));
  fs::create_directories(t.path / "train");
  CHECK_THROWS_WITH(find_layout(t.path, "train"), Catch::Contains("train_tour"));
  layout = find_layout(t.path, "train", t.path / "PairUAV" / "test_tour");
  CHECK(layout.image_root == t.path / "PairUAV" / "test_tour");
}

TEST_CASE("images resolve by relative path, then name, then other extensions", "[dataset]") {
  TempDir t("images");
  const fs::path root = t.path / "train_tour";
  write(root / "s1" / "a.jpeg", "x");
  write(root / "b.png", "x");
  write(root / "s2" / "c.webp", "x");
  CHECK(resolve_image(root, "s1/a.jpeg") == fs::weakly_canonical(root / "s1" / "a.jpeg"));
  CHECK(resolve_image(root, "elsewhere/b.png") == fs::weakly_canonical(root / "b.png"));  // by name
  CHECK(resolve_image(root, "s1/a.jpg") == fs::weakly_canonical(root / "s1" / "a.jpeg"));  // extension
  CHECK(resolve_image(root, "s2/c.jpg") == fs::weakly_canonical(root / "s2" / "c.webp"));
  CHECK(resolve_image(root, "b.jpg") == fs::weakly_canonical(root / "b.png"));
  CHECK(resolve_image(root, "s1\\a.jpeg") == fs::weakly_canonical(root / "s1" / "a.jpeg"));
  CHECK_FALSE(resolve_image(root, "s1/missing.jpeg"));
  CHECK_FALSE(resolve_image(root, ""));
  CHECK_THROWS_WITH(require_image(root, "s1/missing.jpeg"),
                    Catch::Contains("s1/missing.jpeg") && Catch::Contains(root.string()));
}

TEST_CASE("pair JSONs: labels, missing values and errors that name the file and key", "[dataset]") {
  TempDir t("json");
  write(t.path / "ok.json", R"({"image_a": "s/a.jpeg", "image_b": "s/b.jpeg", "heading_num": -12.5, "range_num": "3"})");
  auto labels = read_pair_json(t.path / "ok.json");
  CHECK(labels.image_a == "s/a.jpeg");
  CHECK(labels.image_b == "s/b.jpeg");
  CHECK(labels.heading_num == -12.5);
  CHECK(labels.range_num == 3.0);  // float("3"), as the reference reads it
  write(t.path / "test.json", R"({"image_a": "a.jpeg", "image_b": 7})");
  labels = read_pair_json(t.path / "test.json");
  CHECK(labels.image_b == "7");
  CHECK(std::isnan(labels.heading_num));
  CHECK(std::isnan(labels.range_num));

  write(t.path / "corrupt.json", R"({"image_a": "a.jpeg", "image_b")");
  CHECK_THROWS_WITH(read_pair_json(t.path / "corrupt.json"),
                    Catch::Contains("corrupt.json") && Catch::Contains("not valid JSON"));
  write(t.path / "nokey.json", R"({"image_a": "a.jpeg"})");
  CHECK_THROWS_WITH(read_pair_json(t.path / "nokey.json"),
                    Catch::Contains("nokey.json") && Catch::Contains("image_b"));
  write(t.path / "badnum.json", R"({"image_a": "a", "image_b": "b", "range_num": "far"})");
  CHECK_THROWS_WITH(read_pair_json(t.path / "badnum.json"),
                    Catch::Contains("badnum.json") && Catch::Contains("range_num"));
  CHECK_THROWS_AS(read_pair_json(t.path / "absent.json"), rasr::IoError);  // the OS refused the open
}

TEST_CASE("shards split the rows contiguously like the reference", "[dataset]") {
  CHECK(shard_range(10, 0, 3).begin == 0);
  CHECK(shard_range(10, 0, 3).end == 3);
  CHECK(shard_range(10, 1, 3).end == 6);
  CHECK(shard_range(10, 2, 3).end == 10);
  std::size_t covered = 0;
  for (int s = 0; s < 7; ++s) covered += shard_range(100, s, 7).end - shard_range(100, s, 7).begin;
  CHECK(covered == 100);
  CHECK_THROWS_WITH(shard_range(10, 3, 3), Catch::Contains("--shard-id"));
  CHECK_THROWS_WITH(shard_range(10, 0, 0), Catch::Contains("--num-shards"));
}


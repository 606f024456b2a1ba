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

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("rasr_test_dataset_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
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
  CHECK_THROWS_AS(read_pair_json(t.path / "absent.json"), rasr::InputError);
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

TEST_CASE("numbers are written as Python's repr()", "[dataset]") {
  CHECK(python_float(0.1) == "0.1");
  CHECK(python_float(1e-05) == "1e-05");
  CHECK(python_float(3.0) == "3.0");
  CHECK(python_float(1e16) == "1e+16");
  CHECK(python_float(1e15) == "1000000000000000.0");
  CHECK(python_float(123456789.125) == "123456789.125");
  CHECK(python_float(-0.0) == "-0.0");
  CHECK(python_float(0.0001) == "0.0001");
  CHECK(python_float(2.5e-7) == "2.5e-07");
  CHECK(python_float(1.5e300) == "1.5e+300");
  CHECK(python_float(0.04979900270700455) == "0.04979900270700455");
  CHECK(python_float(100.0) == "100.0");
  CHECK(python_float(5e-324) == "5e-324");
  CHECK(python_float(std::numeric_limits<double>::quiet_NaN()) == "nan");
  CHECK(python_float(-std::numeric_limits<double>::infinity()) == "-inf");
  CHECK(csv_field("plain") == "plain");
  CHECK(csv_field("a,b") == "\"a,b\"");
  CHECK(csv_field("say \"hi\"") == "\"say \"\"hi\"\"\"");
}

TEST_CASE("feature table: blocks, torn lines, resume and commit", "[dataset]") {
  TempDir t("table");
  const fs::path out = t.path / "features.csv";
  const std::vector<std::string> names = {"f0", "f1"};
  FeatureRow ok;
  ok.manifest_index = 0;
  ok.scene_id = "9";
  ok.pair_id = "0002";
  ok.json_rel_path = "9/0002.json";
  ok.image_a = "a.jpeg";
  ok.image_b = "b,c.jpeg";
  ok.heading_num = 8;
  ok.range_num = -0.5;
  ok.is_valid = true;
  ok.pair_wall_seconds = 0.25;
  ok.features = {0.1, std::numeric_limits<double>::quiet_NaN()};
  FeatureRow failed;
  failed.manifest_index = 1;
  failed.scene_id = "9";
  failed.failure_reason = "record:InputError:could not resolve image x";
  {
    FeatureTableWriter w(out, names, false);
    w.add(ok);
    w.flush();
    w.add(failed);
    // Destroyed without commit (a crash after the block): the flushed rows stay in .partial.
  }
  CHECK_FALSE(fs::exists(out));
  const std::string partial = read(t.path / "features.csv.partial");
  const std::string header =
      "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num,"
      "is_valid,failure_reason,pair_wall_seconds,f0,f1\r\n";
  const std::string line0 = "0,9,0002,9/0002.json,a.jpeg,\"b,c.jpeg\",8.0,-0.5,True,,0.25,0.1,nan\r\n";
  const std::string line1 = "1,9,,,,,nan,nan,False,record:InputError:could not resolve image x,0.0,,\r\n";
  CHECK(partial == header + line0 + line1);

  // A torn last line (killed mid-write) is dropped on resume.
  std::ofstream(t.path / "features.csv.partial", std::ios::app) << "2,9,0003,9/00";
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing() == std::vector<std::size_t>{0, 1});
    CHECK(w.has(1));
    CHECK_FALSE(w.has(2));
    FeatureRow next = ok;
    next.manifest_index = 2;
    w.add(next);
    w.commit();
  }
  CHECK_FALSE(fs::exists(t.path / "features.csv.partial"));
  const std::string line2 = "2" + line0.substr(1);
  CHECK(read(out) == header + line0 + line1 + line2);

  // Resuming a finished table continues it; another header is refused, naming the file.
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing().size() == 3);
    w.commit();
  }
  CHECK(read(out) == header + line0 + line1 + line2);
  CHECK_THROWS_WITH(FeatureTableWriter(out, {"other"}, true),
                    Catch::Contains("features.csv") && Catch::Contains("header"));
  // Without --resume a new table replaces the old one only at commit.
  {
    FeatureTableWriter w(out, names, false);
    CHECK(w.existing().empty());
    CHECK(read(out).size() > header.size());
    w.commit();
  }
  CHECK(read(out) == header);

  // A .partial damaged in the middle (a block of zeros where a row was, or a row cut short) is
  // refused, named, and left unchanged: extending it would hide the hole.
  for (const std::string& damage : {std::string(12, '\0') + "\r\n", std::string("1,9,,,,\r\n"),
                                    std::string("x") + line1}) {
    INFO(damage);
    const std::string damaged = header + line0 + damage + line1 + "2,9,00";
    std::ofstream(t.path / "features.csv.partial", std::ios::binary | std::ios::trunc) << damaged;
    CHECK_THROWS_AS(FeatureTableWriter(out, names, true), rasr::InputError);
    CHECK_THROWS_WITH(FeatureTableWriter(out, names, true),
                      Catch::Contains("features.csv.partial") && Catch::Contains("damaged before its last line") &&
                          Catch::Contains("row 2 (line 3)"));
    CHECK(read(t.path / "features.csv.partial") == damaged);
  }
  // Killed while the header was being written: the table starts over.
  std::ofstream(t.path / "features.csv.partial", std::ios::binary | std::ios::trunc) << header.substr(0, 20);
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing().empty());
    w.commit();
  }
  CHECK(read(out) == header);
}

// The pair manifest (read, write, errors naming file/row/column), the whole-scene shard rule and
// the heading_predictions.csv row format.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/dataset.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/manifest.hpp"

namespace fs = std::filesystem;

namespace {

fs::path temp(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_manifest_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

using rasr_test::read;

std::string error_of(const fs::path& p) {
  try {
    rasr::io::read_manifest(p);
  } catch (const rasr::Error& e) {  // InputError for bad rows, IoError for a file that cannot be opened
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("manifest: written and read back, any column order, errors name file, row and column") {
  std::vector<rasr::io::PairRecord> records(3);
  records[0] = {7, "s01", "0001", "s01/0001.json", "s01/a.png", "s01/b.png", 8.0, -1.0};
  records[1] = {2, "s,02", "0002", "s,02/0002.json", "x \"quoted\".png", "b.png", std::nan(""), std::nan("")};
  records[2] = {0, "s01", "0003", "s01/0003.json", "a.png", "a.png", -4.5, 0.1};
  const fs::path path = temp("m.csv");
  rasr::io::write_manifest(path, records);
  const std::string text = read(path);
  CHECK(text.rfind("manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num\r\n", 0) == 0);
  CHECK(text.find("7,s01,0001,s01/0001.json,s01/a.png,s01/b.png,8.0,-1.0\r\n") != std::string::npos);
  CHECK(text.find("2,\"s,02\",0002,\"s,02/0002.json\",\"x \"\"quoted\"\".png\",b.png,,\r\n") != std::string::npos);
  const auto back = rasr::io::read_manifest(path);
  REQUIRE(back.size() == 3);
  for (std::size_t i = 0; i < 3; ++i) {
    INFO(i);
    CHECK(back[i].manifest_index == records[i].manifest_index);
    CHECK(back[i].scene_id == records[i].scene_id);
    CHECK(back[i].json_rel_path == records[i].json_rel_path);
    CHECK(back[i].image_a == records[i].image_a);
    CHECK(back[i].image_b == records[i].image_b);
  }
  CHECK(back[0].heading_num == 8.0);
  CHECK(std::isnan(back[1].range_num));
  CHECK(back[2].range_num == 0.1);

  // Columns in another order, and an extra one.
  const fs::path other = temp("other.csv");
  write(other, "image_b,image_a,extra,range_num,heading_num,json_rel_path,pair_id,scene_id,manifest_index\n"
               "b.png,a.png,x,1.5,12,s/p.json,p,s,0\n");
  const auto o = rasr::io::read_manifest(other);
  REQUIRE(o.size() == 1);
  CHECK(o[0].image_a == "a.png");
  CHECK(o[0].heading_num == 12.0);

  const std::string header = "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num\n";
  const fs::path bad = temp("bad.csv");
  write(bad, "manifest_index,scene_id,pair_id,json_rel_path,image_a,heading_num,range_num\n");
  CHECK_THAT(error_of(bad), Catch::Contains("bad.csv") && Catch::Contains("image_b"));
  write(bad, header + "0,s,p,j,a.png,b.png,1,2\nx1,s,p,j,a.png,b.png,1,2\n");
  CHECK_THAT(error_of(bad), Catch::Contains("bad.csv") && Catch::Contains("row 2") && Catch::Contains("manifest_index"));
  write(bad, header + "0,s,p,j,a.png,b.png,1,2\n1,s,p,j,a.png,b.png,1,2\n0,s,p,j,a.png,b.png,1,2\n");
  CHECK_THAT(error_of(bad), Catch::Contains("row 3") && Catch::Contains("repeats row 1"));
  write(bad, header + "0,s,p,j,a.png,,1,2\n");
  CHECK_THAT(error_of(bad), Catch::Contains("row 1") && Catch::Contains("image_b") && Catch::Contains("empty"));
  write(bad, header + "0,s,p,j,a.png,b.png,north,2\n");
  CHECK_THAT(error_of(bad), Catch::Contains("row 1") && Catch::Contains("heading_num"));
  CHECK_THAT(error_of(temp("absent.csv")), Catch::Contains("absent.csv"));
}

TEST_CASE("shards keep scenes whole: the scene's middle row picks the shard") {
  using rasr::io::scene_shard_rows;
  // Scenes a (4 rows), b (2), c (6), interleaved: a's rows come first in manifest order.
  const std::vector<std::string> scene = {"a", "a", "b", "a", "c", "c", "a", "b", "c", "c", "c", "c"};
  // Middles (twice): a 4, b 2*4+2 = 10, c 2*6+6 = 18, over 2*12 = 24 rows.
  // Two shards: a -> 4*2/24 = 0, b -> 20/24 = 0, c -> 36/24 = 1.
  CHECK(scene_shard_rows(scene, 0, 2) == std::vector<std::size_t>{0, 1, 2, 3, 6, 7});
  CHECK(scene_shard_rows(scene, 1, 2) == std::vector<std::size_t>{4, 5, 8, 9, 10, 11});
  // Three shards: a -> 12/24 = 0, b -> 30/24 = 1, c -> 54/24 = 2.
  CHECK(scene_shard_rows(scene, 0, 3) == std::vector<std::size_t>{0, 1, 3, 6});
  CHECK(scene_shard_rows(scene, 1, 3) == std::vector<std::size_t>{2, 7});
  CHECK(scene_shard_rows(scene, 2, 3) == std::vector<std::size_t>{4, 5, 8, 9, 10, 11});
  // More shards than scenes: some are empty; together they still cover every row once.
  std::vector<std::size_t> all;
  for (long long k = 0; k < 7; ++k) {
    const auto rows = scene_shard_rows(scene, k, 7);
    all.insert(all.end(), rows.begin(), rows.end());
  }
  std::sort(all.begin(), all.end());
  CHECK(all.size() == scene.size());
  for (std::size_t i = 0; i < all.size(); ++i) CHECK(all[i] == i);
  CHECK(scene_shard_rows(scene, 0, 1).size() == scene.size());
  CHECK(scene_shard_rows({}, 0, 4).empty());
  CHECK_THROWS_AS(scene_shard_rows(scene, 2, 2), rasr::InvalidArgument);
  CHECK_THROWS_AS(scene_shard_rows(scene, 0, 0), rasr::InvalidArgument);
}

TEST_CASE("heading_predictions.csv rows: metadata quoted as Python's csv does, heading with 6 decimals") {
  CHECK(rasr::io::heading_predictions_header(rasr::io::heading_metadata_columns()) ==
        "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_pred\r\n");
  CHECK(rasr::io::heading_predictions_line({"3", "s,1", "p"}, 12.3456789) == "3,\"s,1\",p,12.345679\r\n");
  CHECK(rasr::io::heading_predictions_line({"4"}, 359.9999999, {"x"}) == "4,360.000000,x\r\n");
  CHECK(rasr::io::heading_value(std::nan("")) == "nan");
  // The geometric heading's table: distance_geo after heading_pred, before any extra column.
  CHECK(rasr::io::geometric_headings_header({"manifest_index"}, {"x"}) == "manifest_index,heading_pred,distance_geo,x\r\n");
  CHECK(rasr::io::geometric_headings_line({"5"}, 40.0, -12.5000004) == "5,40.000000,-12.500000\r\n");
  CHECK(rasr::io::geometric_headings_line({"6"}, std::nan(""), std::nan(""), {"y"}) == "6,nan,nan,y\r\n");
}

// rasr::io::merge_shards and rasr-merge: shards of a table, cut by hand from one table, merge
// back to that table byte for byte whatever order they come in; every kind of bad shard set is
// refused with the shard file and row named, and nothing is written.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/merge.hpp"

namespace fs = std::filesystem;
using Catch::Contains;

namespace {

using rasr_test::read;

using rasr_test::write;

struct Work {
  fs::path dir = fs::temp_directory_path() / ("rasr_test_merge_" + std::to_string(::getpid()));
  Work() {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~Work() { fs::remove_all(dir); }
};

const std::string kHeader = "manifest_index,scene_id,pair_id,is_valid,failure_reason,f1\r\n";

// Row i of a feature-like table; row 4 failed with a quoted reason holding a comma, a quote and
// a line break (a record spanning two lines).
std::string row(std::size_t i) {
  if (i == 4) return "4,s01,0004,False,\"record:InputError:a, \"\"b\"\"\nsecond line\",\r\n";
  return std::to_string(i) + ",s0" + std::to_string(i / 3) + ",000" + std::to_string(i) + ",True,," +
         std::to_string(0.25 * static_cast<double>(i)) + "\r\n";
}

std::string rows(std::size_t begin, std::size_t end) {
  std::string out;
  for (std::size_t i = begin; i < end; ++i) out += row(i);
  return out;
}

std::vector<fs::path> shards_of(const fs::path& dir, const std::vector<std::pair<std::size_t, std::size_t>>& ranges,
                                const std::vector<std::string>& names) {
  std::vector<fs::path> out;
  for (std::size_t k = 0; k < ranges.size(); ++k) {
    out.push_back(dir / names[k]);
    write(out.back(), kHeader + rows(ranges[k].first, ranges[k].second));
  }
  return out;
}

std::string merge_error(const std::vector<fs::path>& shards, const fs::path& out,
                        const rasr::io::MergeOptions& options = {}) {
  try {
    rasr::io::merge_shards(shards, out, options);
  } catch (const rasr::InputError& e) {
    return e.what();
  }
  return "";
}

rasr::io::MergeOptions quiet() {
  rasr::io::MergeOptions o;
  o.progress = false;
  return o;
}

}  // namespace

TEST_CASE("merge: shards in glob order give the single table byte for byte", "[merge]") {
  const Work w;
  const std::string whole = kHeader + rows(0, 12);
  // Glob order (shard_1, shard_10, shard_2, shard_3) is not content order; one shard is empty.
  const auto shards = shards_of(w.dir, {{0, 3}, {9, 12}, {3, 7}, {7, 7}, {7, 9}},
                                {"shard_1.csv", "shard_10.csv", "shard_2.csv", "shard_20.csv", "shard_3.csv"});
  auto options = quiet();
  options.expected_rows = 12;
  const auto report = rasr::io::merge_shards(shards, w.dir / "merged.csv", options);
  CHECK(read(w.dir / "merged.csv") == whole);
  CHECK(report.rows == 12);
  CHECK(report.shards == 5);
  CHECK(report.invalid_rows == 1);
  CHECK(report.bytes == whole.size());
  REQUIRE(report.order.size() == 5);
  CHECK(report.order[0].filename() == "shard_1.csv");
  CHECK(report.order[1].filename() == "shard_2.csv");
  CHECK(report.order[2].filename() == "shard_3.csv");
  CHECK(report.order[3].filename() == "shard_10.csv");
  CHECK_FALSE(fs::exists(w.dir / ("merged.csv.tmp." + std::to_string(::getpid()))));

  // A heading_predictions.csv (no is_valid column, LF line ends) merges the same way.
  write(w.dir / "h1.csv", "manifest_index,scene_id,heading_pred\n2,s,3.000000\n");
  write(w.dir / "h0.csv", "manifest_index,scene_id,heading_pred\n0,s,1.000000\n1,s,359.500000\n");
  const auto h = rasr::io::merge_shards({w.dir / "h1.csv", w.dir / "h0.csv"}, w.dir / "heading.csv", quiet());
  CHECK(read(w.dir / "heading.csv") == "manifest_index,scene_id,heading_pred\n0,s,1.000000\n1,s,359.500000\n2,s,3.000000\n");
  CHECK(h.invalid_rows == 0);
}

TEST_CASE("merge: a gap, a duplicate, another header, a torn or unfinished shard are refused", "[merge]") {
  const Work w;
  const fs::path out = w.dir / "merged.csv";
  write(out, "an older merge\n");  // must survive every failed merge below

  SECTION("gap") {
    const auto shards = shards_of(w.dir, {{5, 9}, {0, 4}}, {"b.csv", "a.csv"});
    const std::string e = merge_error(shards, out, quiet());
    CHECK_THAT(e, Contains("b.csv, row 1 (line 2)") && Contains("manifest_index 5 where 4 was expected") &&
                      Contains("row 4 is missing"));
  }
  SECTION("gap at the start") {
    const auto shards = shards_of(w.dir, {{2, 5}}, {"a.csv"});
    CHECK_THAT(merge_error(shards, out, quiet()), Contains("a.csv, row 1") && Contains("rows 0..1 are"));
  }
  SECTION("duplicate") {
    const auto shards = shards_of(w.dir, {{0, 6}, {5, 9}}, {"a.csv", "b.csv"});
    const std::string e = merge_error(shards, out, quiet());
    CHECK_THAT(e, Contains("b.csv, row 1") && Contains("manifest_index 5 appears twice") && Contains("a.csv, row 6"));
  }
  SECTION("out of order inside a shard") {
    write(w.dir / "a.csv", kHeader + row(0) + row(2) + row(1));
    CHECK_THAT(merge_error({w.dir / "a.csv"}, out, quiet()), Contains("a.csv, row 2 (line 3)"));
  }
  SECTION("header mismatch") {
    auto shards = shards_of(w.dir, {{0, 3}}, {"a.csv"});
    write(w.dir / "b.csv", "manifest_index,scene_id,pair_id,is_valid,failure_reason,f2\r\n" + rows(3, 5));
    shards.push_back(w.dir / "b.csv");
    CHECK_THAT(merge_error(shards, out, quiet()), Contains("b.csv") && Contains("column 6") && Contains("\"f2\""));
    write(w.dir / "c.csv", "manifest_index,scene_id,pair_id,is_valid,failure_reason,f1\n" + rows(3, 5));
    shards.back() = w.dir / "c.csv";
    CHECK_THAT(merge_error(shards, out, quiet()), Contains("c.csv") && Contains("line ends"));
  }
  SECTION("torn last line") {
    auto shards = shards_of(w.dir, {{0, 3}}, {"a.csv"});
    write(w.dir / "b.csv", kHeader + rows(3, 5) + "5,s01,00");
    shards.push_back(w.dir / "b.csv");
    CHECK_THAT(merge_error(shards, out, quiet()), Contains("b.csv, row 3 (line 5)") && Contains("torn"));  // row 4 spans lines 3-4
  }
  SECTION("missing fields") {
    write(w.dir / "a.csv", kHeader + row(0) + "1,s00,0001,True\r\n");
    CHECK_THAT(merge_error({w.dir / "a.csv"}, out, quiet()), Contains("a.csv, row 2") && Contains("4 fields") &&
                                                                   Contains("header has 6"));
  }
  SECTION("missing last shard") {
    const auto shards = shards_of(w.dir, {{0, 3}, {3, 6}}, {"a.csv", "b.csv"});
    auto options = quiet();
    options.expected_rows = 9;
    CHECK_THAT(merge_error(shards, out, options), Contains("0..5 (6 rows), expected 9"));
  }
  SECTION("unfinished shard") {
    write(w.dir / "a.csv.partial", kHeader + rows(0, 2));
    CHECK_THAT(merge_error({w.dir / "a.csv.partial"}, out, quiet()), Contains("a.csv.partial") && Contains("unfinished"));
  }
  SECTION("no manifest_index") {
    write(w.dir / "a.csv", "scene_id,heading_pred\ns,1\n");
    CHECK_THAT(merge_error({w.dir / "a.csv"}, out, quiet()), Contains("a.csv") && Contains("no manifest_index"));
  }
  CHECK(read(out) == "an older merge\n");
}

TEST_CASE("rasr-merge: the tool merges, reports and fails with the shard named", "[merge][tool]") {
  const Work w;
  const auto shards = shards_of(w.dir, {{4, 8}, {0, 4}}, {"s_10.csv", "s_2.csv"});
  const std::string tool = std::string(RASR_BIN_DIR) + "/rasr-merge";
  const fs::path log = w.dir / "log";
  auto run = [&](const std::string& args) {
    const int status = std::system((tool + " " + args + " > " + log.string() + " 2>&1").c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  REQUIRE(run("--quiet --expected-rows 8 --out " + (w.dir / "m.csv").string() + " " + shards[0].string() + " " +
              shards[1].string()) == 0);
  CHECK(read(w.dir / "m.csv") == kHeader + rows(0, 8));
  CHECK_THAT(read(log), Contains("\"rows\": 8") && Contains("\"invalid_rows\": 1"));
  CHECK(run("--quiet --out " + (w.dir / "n.csv").string() + " " + shards[0].string()) == 1);
  CHECK_THAT(read(log), Contains("s_10.csv, row 1") && Contains("rows 0..3 are"));
  CHECK_FALSE(fs::exists(w.dir / "n.csv"));
  CHECK(run("--help") == 0);
  CHECK_THAT(read(log), Contains("--expected-rows"));
}

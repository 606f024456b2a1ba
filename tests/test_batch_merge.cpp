// rasr::batch::merge_shards and rasr-merge: shards of a table, cut by hand from one table, merge
// back to that table byte for byte whatever order they come in; every kind of bad shard set is
// refused with the shard file and row named, and nothing is written.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"
#include "log_capture.hpp"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/batch/merge.hpp"
#include "rasr/io/shard_identity.hpp"
#include "build_paths.hpp"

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
                        const rasr::batch::MergeOptions& options = {}) {
  try {
    rasr::batch::merge_shards(shards, out, options);
  } catch (const rasr::InputError& e) {
    return e.what();
  }
  return "";
}

// Shards without identities merge only with a row count given; the refusals below all come
// before that count is compared.
rasr::batch::MergeOptions quiet(std::size_t expected_rows = 1000) {
  rasr::batch::MergeOptions o;
  o.progress = false;
  o.expected_rows = expected_rows;
  return o;
}

rasr::batch::MergeOptions no_flags() {
  rasr::batch::MergeOptions o;
  o.progress = false;
  return o;
}

const std::string kDigest = rasr::formats::sha256_hex("the pair list of the split");

// Shards 0..K-1 of a 12-row split (rows cut as given), each with its identity beside it.
std::vector<fs::path> identified_shards(const fs::path& dir, const std::vector<std::pair<std::size_t, std::size_t>>& ranges,
                                        const std::string& digest = kDigest) {
  std::vector<fs::path> out;
  for (std::size_t k = 0; k < ranges.size(); ++k) {
    out.push_back(dir / ("features_" + std::to_string(k) + ".csv"));
    write(out.back(), kHeader + rows(ranges[k].first, ranges[k].second));
    rasr::io::write_shard_identity(out.back(), {static_cast<long long>(ranges.size()), static_cast<long long>(k), 12,
                                                ranges[k].second - ranges[k].first, digest});
  }
  return out;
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
  const auto report = rasr::batch::merge_shards(shards, w.dir / "merged.csv", options);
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
  const auto h = rasr::batch::merge_shards({w.dir / "h1.csv", w.dir / "h0.csv"}, w.dir / "heading.csv", quiet(3));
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
  CHECK(run("--quiet --expected-rows 8 --out " + (w.dir / "n.csv").string() + " " + shards[0].string()) == 1);
  CHECK_THAT(read(log), Contains("s_10.csv, row 1") && Contains("rows 0..3 are"));
  CHECK_FALSE(fs::exists(w.dir / "n.csv"));
  // Without identities and without a row count, a set cannot be proven complete: refused.
  CHECK(run("--quiet --out " + (w.dir / "n.csv").string() + " " + shards[1].string()) == 1);
  CHECK_THAT(read(log), Contains("s_2.csv") && Contains("no shard identity") && Contains("--expected-rows"));
  CHECK_FALSE(fs::exists(w.dir / "n.csv"));

  // With identities (as sharded extraction writes them) no flag is needed, and a missing last
  // shard is named.
  const auto id = identified_shards(w.dir, {{0, 5}, {5, 9}, {9, 12}});
  REQUIRE(run("--quiet --out " + (w.dir / "i.csv").string() + " " + id[2].string() + " " + id[0].string() + " " +
              id[1].string()) == 0);
  CHECK(read(w.dir / "i.csv") == kHeader + rows(0, 12));
  CHECK_THAT(read(log), Contains("\"num_shards\": 3") && Contains(kDigest));
  CHECK(run("--quiet --out " + (w.dir / "j.csv").string() + " " + id[0].string() + " " + id[1].string()) == 1);
  CHECK_THAT(read(log), Contains("1 of the 3 shards missing: shard 2"));
  CHECK_FALSE(fs::exists(w.dir / "j.csv"));
  CHECK(run("--help") == 0);
  CHECK_THAT(read(log), Contains("--expected-rows"));
}

TEST_CASE("merge: shard identities prove the set complete without --expected-rows", "[merge]") {
  const Work w;
  const fs::path out = w.dir / "merged.csv";
  const auto shards = identified_shards(w.dir, {{0, 4}, {4, 4}, {4, 9}, {9, 12}});  // shard 1 is empty

  const auto report = rasr::batch::merge_shards({shards[3], shards[1], shards[0], shards[2]}, out, no_flags());
  CHECK(read(out) == kHeader + rows(0, 12));
  CHECK(report.rows == 12);
  CHECK(report.num_shards == 4);
  CHECK(report.pair_list_sha256 == kDigest);
  // A row count that disagrees with the identities is refused too.
  CHECK_THAT(merge_error(shards, w.dir / "x.csv", quiet(13)), Contains("split of 12 pairs, --expected-rows says 13"));

  write(out, "an older merge\n");  // must survive every refusal below
  SECTION("missing last shard") {
    CHECK_THAT(merge_error({shards[0], shards[1], shards[2]}, out, no_flags()),
               Contains("1 of the 4 shards missing: shard 3") && Contains("split of 12 pairs"));
  }
  SECTION("missing inner shards") {
    CHECK_THAT(merge_error({shards[0], shards[3]}, out, no_flags()), Contains("2 of the 4 shards missing: shards 1, 2"));
  }
  SECTION("duplicate shard") {
    fs::copy_file(shards[2], w.dir / "copy.csv");
    fs::copy_file(rasr::io::shard_identity_path(shards[2]), rasr::io::shard_identity_path(w.dir / "copy.csv"));
    CHECK_THAT(merge_error({shards[0], shards[1], shards[2], w.dir / "copy.csv", shards[3]}, out, no_flags()),
               Contains("shard 2 of 4 given twice") && Contains("copy.csv") && Contains("features_2.csv"));
  }
  SECTION("foreign shard: another pair list") {
    const fs::path other = w.dir / "other";
    fs::create_directories(other);
    const auto foreign = identified_shards(other, {{0, 4}, {4, 4}, {4, 9}, {9, 12}}, rasr::formats::sha256_hex("x"));
    CHECK_THAT(merge_error({shards[0], shards[1], foreign[2], shards[3]}, out, no_flags()),
               Contains("other/features_2.csv: a foreign shard"));
  }
  SECTION("foreign shard: another shard count") {
    const fs::path other = w.dir / "other";
    fs::create_directories(other);
    const auto foreign = identified_shards(other, {{0, 6}, {6, 12}});
    CHECK_THAT(merge_error({shards[0], shards[1], shards[2], foreign[1]}, out, no_flags()),
               Contains("a foreign shard") && Contains("shard 1 of 2"));
  }
  SECTION("a shard without identity among identified ones") {
    fs::remove(rasr::io::shard_identity_path(shards[1]));
    CHECK_THAT(merge_error(shards, out, no_flags()), Contains("features_1.csv: no shard identity"));
  }
  SECTION("a shard cut short") {
    write(shards[2], kHeader + rows(4, 8));
    CHECK_THAT(merge_error(shards, out, no_flags()),
               Contains("features_2.csv: 4 rows where its identity") && Contains("says 5"));
  }
  SECTION("malformed identity") {
    write(rasr::io::shard_identity_path(shards[0]), "{\"num_shards\": 4}");
    CHECK_THAT(merge_error(shards, out, no_flags()), Contains("features_0.csv.shard.json") && Contains("shard_id"));
  }
  CHECK(read(out) == "an older merge\n");
}

TEST_CASE("merge: progress goes to the options' log sink, not to stderr or the default sink", "[merge]") {
  const Work w;
  const auto shards = shards_of(w.dir, {{0, 5}, {5, 12}}, {"a.csv", "b.csv"});
  rasr_test::LogCapture given;
  rasr::batch::MergeOptions options;
  options.expected_rows = 12;
  options.log = given.sink();
  given.run([&] { rasr::batch::merge_shards(shards, w.dir / "merged.csv", options); });
  CHECK(rasr_test::LogCapture::any_starts_with(given.given, "rasr-merge: "));
  CHECK(given.defaults.empty());
  CHECK(given.stderr_text.empty());
  // Without a sink the process default receives the same lines (the tools install a printing one).
  rasr_test::LogCapture fallback;
  options.log = {};
  fallback.run([&] { rasr::batch::merge_shards(shards, w.dir / "merged2.csv", options); });
  CHECK(rasr_test::LogCapture::any_starts_with(fallback.defaults, "rasr-merge: "));
  CHECK(fallback.stderr_text.empty());
}

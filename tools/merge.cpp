// rasr-merge: the shards of a split job joined into one table, checked and byte-exact.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <filesystem>
#include <iostream>
#include <optional>

#include "cli/tool.hpp"
#include "rasr/error.hpp"
#include "rasr/batch/merge.hpp"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{
      "rasr-merge: join the shards of a split job (feature tables or heading_predictions.csv files\n"
      "written by `rasr-pairuav --stage extract --num-shards K --shard-id I` or `rasr-extract\n"
      "--num-shards K --shard-id I`) into the table a single process would have written.\n\n"
      "Shards may come in any order (a shell glob puts shard_10 before shard_2): they are ordered by\n"
      "their first manifest_index. Checks: the set is complete, by each shard's identity (SHARD.shard.json,\n"
      "written beside it by the sharded extraction: shard count, shard id, the split's pair count, a\n"
      "digest of its pair list): every shard 0..K-1 of one split once, each with all its rows, so a\n"
      "missing, duplicate or foreign shard is refused and named; every shard has the same header line;\n"
      "manifest_index runs 0..N-1 over all rows with no gap and no duplicate (and N equals\n"
      "--expected-rows when given, which also lets shards without identities merge);\n"
      "no shard is unfinished (.partial) or torn (last line cut off). A problem is reported with the\n"
      "shard file, row and line, and nothing is written. Rows are copied byte for byte; the output is\n"
      "written to a temporary name and renamed.\n\n"
      "Examples:\n"
      "  rasr-merge --out out/features.csv out/shards/features_*.csv\n"
      "  rasr-merge --out out/heading_predictions.csv out/shards/heading_predictions_*.csv\n"};
  std::vector<std::string> shards;
  std::string out;
  std::optional<std::size_t> expected_rows;
  bool quiet = false;
  app.add_option("shards", shards, "shard files, any order")->required()->expected(1, -1)->check(CLI::ExistingFile);
  app.add_option("--out", out, "merged table to write")->required();
  app.add_option("--expected-rows", expected_rows,
                 "fail unless the shards hold exactly this many rows (needed for shards without identities)");
  app.add_flag("--quiet", quiet, "no progress on stderr");
  if (auto rc = rasr::cli::parse(app, "rasr-merge", argc, argv)) return *rc;
  return rasr::cli::guarded("rasr-merge", [&] {
    rasr::batch::MergeOptions options;
    options.expected_rows = expected_rows;
    options.progress = !quiet;
    const std::vector<fs::path> paths(shards.begin(), shards.end());
    const auto report = rasr::batch::merge_shards(paths, out, options);
    std::cout << fmt::format(
        "{{\n  \"out\": \"{}\",\n  \"rows\": {},\n  \"shards\": {},\n  \"num_shards\": {},\n"
        "  \"pair_list_sha256\": \"{}\",\n  \"invalid_rows\": {},\n  \"bytes\": {},\n  \"seconds\": {:.3f}\n}}\n",
        out, report.rows, report.shards, report.num_shards, report.pair_list_sha256, report.invalid_rows, report.bytes,
        report.seconds);
    return 0;
  });
}

// End to end: a small PairUAV-layout dataset made here goes through rasr-extract (fixture
// MASt3R), rasr-heads, rasr-heading and rasr-calibrate to a result.txt with one line per pair;
// plus rasr-extract's failure rows, resume and shards, and rasr-descriptor's golden output.
#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rasr/descriptor.hpp"
#include "rasr/io/csv.hpp"
#include "kill_schedule.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kBin = RASR_BIN_DIR;

using rasr_test::read;

using rasr_test::write;

// Runs a tool; its stderr lands in `log`. Returns the exit status.
int run(const std::string& args, const fs::path& log) {
  const std::string cmd = args + " > " + (log.string() + ".out") + " 2> " + log.string();
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string tool(const char* name) { return (kBin / name).string(); }

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::size_t col(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    REQUIRE(it != header.end());
    return static_cast<std::size_t>(it - header.begin());
  }
};

Table read_table(const fs::path& path) {
  rasr::io::CsvReader csv(path);
  Table t;
  t.header = csv.header();
  while (csv.next()) {
    std::vector<std::string> row;
    for (std::size_t i = 0; i < csv.fields(); ++i) row.emplace_back(csv.field(i));
    t.rows.push_back(std::move(row));
  }
  return t;
}

// The table's lines without the pair_wall_seconds cell (timings differ between runs).
std::vector<std::string> lines_without_timing(const fs::path& path) {
  std::istringstream in(read(path));
  std::vector<std::string> out;
  const std::regex timing(R"(^((?:[^,]*,){10})[^,]*,)");
  for (std::string line; std::getline(in, line);) {
    // Quoted failure reasons hold commas; only valid rows (no reason) are compared cell-wise.
    out.push_back(std::regex_replace(line, timing, "$1T,"));
  }
  return out;
}

struct Dataset {
  fs::path root;
  Dataset() {
    root = fs::temp_directory_path() / ("rasr_test_extract_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const fs::path json = root / "train", images = root / "train_tour";
    fs::create_directories(images / "s01");
    fs::copy_file(kData / "mast3r" / "image_a.png", images / "s01" / "a.png");
    fs::copy_file(kData / "mast3r" / "image_b.png", images / "b.png");  // found by name
    // A JPEG referenced as .jpg: found through the other extensions.
    cv::imwrite((images / "s01" / "c.jpeg").string(), cv::imread((kData / "mast3r" / "image_b.png").string()));
    write(images / "s01" / "broken.png", "not an image");
    auto pair = [&](const std::string& rel, const std::string& a, const std::string& b, int k) {
      write(json / rel, "{\"image_a\": \"" + a + "\", \"image_b\": \"" + b + "\", \"heading_num\": " +
                            std::to_string(4 * k) + ", \"range_num\": " + std::to_string(-k / 2.0) + "}");
    };
    // Row numbers in the walking order (file stems compare as strings: 0003 < 0010).
    pair("s01/0001.json", "s01/a.png", "s01/b.png", 2);       // 0: the fixture pair
    pair("s01/0002.json", "s01/b.png", "s01/a.png", -2);      // 1: reversed
    pair("s01/0010.json", "s01/a.png", "s01/c.jpg", 5);       // 3: extension fallback
    pair("s01/0003.json", "s01/a.png", "s01/missing.png", 1); // 2: missing image
    write(json / "s02" / "0001.json", "{\"image_a\": \"s01/a.png\", \"image_b\"");  // 4: corrupt
    pair("s02/0002.json", "s01/a.png", "s01/a.png", 0);       // 5: self-pair
    pair("s02/0003.json", "s01/broken.png", "s01/a.png", 3);  // 6: undecodable image
  }
  ~Dataset() { fs::remove_all(root); }
};

std::string extract_cmd(const Dataset& d, const fs::path& out, const std::string& extra = "") {
  return tool("rasr-extract") + " --data-root " + d.root.string() + " --split train --backbone " +
         (kData / "mast3r" / "model.pth").string() + " --image-size 128 --flush-every 2 --threads 1 --out " +
         out.string() + " " + extra;
}

}  // namespace

TEST_CASE("rasr-extract -> rasr-heads -> rasr-heading -> rasr-calibrate on a small dataset", "[e2e]") {
  const Dataset d;
  const fs::path work = d.root / "work";
  fs::create_directories(work);
  const fs::path features = work / "features.csv";
  REQUIRE(run(extract_cmd(d, features), work / "extract.log") == 0);
  INFO(read(work / "extract.log"));
  CHECK_FALSE(fs::exists(work / "features.csv.partial"));

  const Table t = read_table(features);
  // Header: the metadata columns, then the 422 descriptor names in order.
  REQUIRE(t.header.size() == 11 + 422);
  CHECK(t.header[0] == "manifest_index");
  CHECK(t.header[10] == "pair_wall_seconds");
  const auto& names = rasr::descriptor::feature_names();
  CHECK(std::equal(names.begin(), names.end(), t.header.begin() + 11));
  REQUIRE(t.rows.size() == 7);
  const std::vector<std::string> order = {"s01/0001.json", "s01/0002.json", "s01/0003.json",
                                          "s01/0010.json", "s02/0001.json", "s02/0002.json",
                                          "s02/0003.json"};
  const std::size_t rel = t.col("json_rel_path"), valid = t.col("is_valid"), reason = t.col("failure_reason");
  for (std::size_t i = 0; i < 7; ++i) {
    INFO("row " << i);
    CHECK(t.rows[i][0] == std::to_string(i));
    CHECK(t.rows[i][rel] == order[i]);
  }
  const std::vector<std::string> validity = {"True", "True", "False", "True", "False", "True", "False"};
  for (std::size_t i = 0; i < 7; ++i) {
    INFO("row " << i << ": " << t.rows[i][reason]);
    CHECK(t.rows[i][valid] == validity[i]);
    CHECK(t.rows[i][reason].empty() == (validity[i] == "True"));
  }
  CHECK_THAT(t.rows[2][reason], Catch::StartsWith("record:InputError:could not resolve image s01/missing.png"));
  CHECK_THAT(t.rows[4][reason], Catch::StartsWith("record:InputError:") && Catch::Contains("0001.json") &&
                                    Catch::Contains("not valid JSON"));
  CHECK_THAT(t.rows[6][reason], Catch::StartsWith("prepare:InputError:") && Catch::Contains("broken.png"));
  CHECK(t.rows[0][t.col("heading_num")] == "8.0");
  CHECK(t.rows[0][t.col("range_num")] == "-1.0");
  CHECK(t.rows[4][t.col("heading_num")] == "nan");
  CHECK(t.rows[2][11].empty());  // failed rows leave the features empty

  // The fixture pair's row is the reference descriptor of the reference model's outputs: our
  // preprocessing and backbone agree with the reference to float rounding.
  {
    rasr::io::CsvReader expected(kData / "mast3r" / "descriptor.expected.csv");
    std::size_t i = 0, bad = 0;
    while (expected.next()) {
      const double e = expected.number(1), g = std::stod(t.rows[0][11 + i]);
      if (std::abs(g - e) > 1e-5 + 1e-4 * std::abs(e) && bad++ < 5) {
        INFO(names[i] << ": " << g << " vs reference " << e);
        CHECK(false);
      }
      ++i;
    }
    CHECK(i == 422);
    CHECK(bad == 0);
  }

  // Distance heads (the fixture heads and the released head c) read the table by feature name.
  const fs::path heads = work / "heads";
  REQUIRE(run(tool("rasr-heads") + " --features " + features.string() + " --model " +
                  (kData / "heads" / "hierarchical.pt").string() + " --model " +
                  (kData / "heads" / "specialist.pt").string() + " --release --model " +
                  (kData / "heads" / "bucket_hybrid.pt").string() + " --out " + heads.string() + " --quiet",
              work / "heads.log") == 0);
  // Heading: the public ridge baseline fitted on the table's own labels, rows kept aligned.
  REQUIRE(run(tool("rasr-heading") + " --quiet fit --features " + features.string() + " --out " +
                  (work / "ridge.json").string(),
              work / "fit.log") == 0);
  REQUIRE(run(tool("rasr-heading") + " --quiet predict --features " + features.string() + " --model " +
                  (work / "ridge.json").string() + " --non-finite mean --out " +
                  (work / "heading.csv").string(),
              work / "predict.log") == 0);
  const fs::path result = work / "calibrated";
  REQUIRE(run(tool("rasr-calibrate") + " --heads " + (heads / "distance_head_hierarchical.csv").string() + " " +
                  (heads / "distance_head_specialist.csv").string() + " " + (heads / "distance_head_c.csv").string() +
                  " " + (heads / "distance_head_bucket_hybrid.csv").string() + " --heading " +
                  (work / "heading.csv").string() + " --expected-rows 7 --out " + result.string() + " --quiet",
              work / "calibrate.log") == 0);
  std::istringstream lines(read(result / "result.txt"));
  std::vector<std::string> out;
  for (std::string line; std::getline(lines, line);) out.push_back(line);
  REQUIRE(out.size() == 7);  // one line per pair, failed pairs included
  const std::regex line_format(R"(^-?\d+\.\d{6} -?\d+\.\d{6}\r?$)");
  for (std::size_t i = 0; i < out.size(); ++i) {
    INFO("result line " << i << ": " << out[i]);
    CHECK(std::regex_match(out[i], line_format));
    const double distance = std::stod(out[i].substr(out[i].find(' ') + 1));
    CHECK(std::abs(distance / 2.5 - std::round(distance / 2.5)) < 1e-9);  // the command grid
  }
  CHECK_THAT(out[5], Catch::StartsWith("0.000000 0.000000"));  // the self-pair
}

TEST_CASE("rasr-extract resumes a killed run and splits work into shards", "[e2e]") {
  const Dataset d;
  const fs::path work = d.root / "work";
  fs::create_directories(work);
  const fs::path full = work / "full.csv";
  REQUIRE(run(extract_cmd(d, full), work / "full.log") == 0);
  const std::vector<std::string> reference = lines_without_timing(full);
  REQUIRE(reference.size() == 8);

  // A run killed after its second block: header + 4 rows, then a torn line.
  const std::string text = read(full);
  std::size_t cut = 0;
  for (int i = 0; i < 5; ++i) cut = text.find('\n', cut) + 1;
  const fs::path resumed = work / "resumed.csv";
  write(work / "resumed.csv.partial", text.substr(0, cut) + "4,s02,00");
  REQUIRE(run(extract_cmd(d, resumed, "--resume"), work / "resume.log") == 0);
  INFO(read(work / "resume.log"));
  CHECK(lines_without_timing(resumed) == reference);
  CHECK(read(resumed).substr(0, cut) == text.substr(0, cut));  // earlier rows untouched
  CHECK_THAT(read(work / "resume.log"), Catch::Contains("3 to do"));

  // Two shards of whole scenes (s01: rows 0..3, s02: rows 4..6) cover the table, in order,
  // without overlap.
  REQUIRE(run(extract_cmd(d, work / "s0.csv", "--num-shards 2 --shard-id 0"), work / "s0.log") == 0);
  REQUIRE(run(extract_cmd(d, work / "s1.csv", "--num-shards 2 --shard-id 1"), work / "s1.log") == 0);
  std::vector<std::string> joined = lines_without_timing(work / "s0.csv");
  const std::vector<std::string> second = lines_without_timing(work / "s1.csv");
  CHECK(joined.size() == 5);  // header + rows 0..3
  CHECK(second.front() == joined.front());
  joined.insert(joined.end(), second.begin() + 1, second.end());
  CHECK(joined == reference);
}

TEST_CASE("rasr-extract killed 10 times at seeded moments resumes to the uninterrupted table", "[e2e][kill]") {
  const Dataset d;
  const fs::path work = d.root / "work";
  fs::create_directories(work);
  // More valid pairs, so that the rows and not only the model load take time.
  for (int i = 0; i < 12; ++i)
    write(d.root / "train" / "s03" / ("k" + std::to_string(100 + i) + ".json"),
          "{\"image_a\": \"s01/a.png\", \"image_b\": \"s01/b.png\", \"heading_num\": 4, \"range_num\": -0.5}");
  const auto argv = [&](const fs::path& out) {
    return std::vector<std::string>{tool("rasr-extract"), "--data-root", d.root.string(), "--split", "train",
                                    "--backbone", (kData / "mast3r" / "model.pth").string(), "--image-size", "128",
                                    "--flush-every", "1", "--threads", "1", "--resume", "--out", out.string()};
  };
  double full = 0, idle = 0;
  REQUIRE(rasr::test::run_to_end(argv(work / "full.csv"), &full) == 0);
  // A resume with nothing left to do: the fixed cost (model load, scan) of every run.
  REQUIRE(rasr::test::run_to_end(argv(work / "full.csv"), &idle) == 0);
  const std::vector<std::string> reference = lines_without_timing(work / "full.csv");
  const double rows = static_cast<double>(reference.size() - 1);
  const fs::path out = work / "killed.csv", partial = work / "killed.csv.partial";
  std::size_t landed = 0, tries = 0;
  // Each kill falls at a seeded fraction of the run it interrupts, estimated from the rows the
  // earlier runs left to do, so that the moments spread over loading and writing alike. On a
  // loaded machine a run can take a fraction of the time measured above: a kill that misses (the
  // run ended first) halves the estimate for the next, until ten have landed.
  double scale = 1.0;
  for (double fraction : rasr::test::kill_schedule(20260614, 30, 1.0)) {
    if (landed == 10) break;
    ++tries;
    double left = rows;
    if (fs::exists(out)) left = 0;
    else if (fs::exists(partial)) {
      const std::string text = read(partial);
      left -= static_cast<double>(std::count(text.begin(), text.end(), '\n')) - 1;
    }
    // Every run takes at least about the fixed cost; run times vary on a busy machine, so the
    // fixed part counts half.
    const double fixed = std::min(idle, full);
    const double delay = scale * fraction * (0.5 * fixed + (full - fixed) * std::max(0.0, left) / rows);
    INFO("killed after " << delay << " s with " << left << " rows left (full run " << full << " s, idle " << idle << " s)");
    if (rasr::test::run_and_kill(argv(out), delay)) ++landed;
    else scale *= 0.5;
    // The table appears only when complete.
    if (fs::exists(out)) CHECK(lines_without_timing(out) == reference);
  }
  WARN("rasr-extract kill test: " << landed << " kills landed in " << tries << " tries (full run " << full << " s, idle "
                                    << idle << " s)");
  CHECK(landed == 10);
  REQUIRE(rasr::test::run_to_end(argv(out)) == 0);
  CHECK(lines_without_timing(out) == reference);
  CHECK_FALSE(fs::exists(work / "killed.csv.partial"));
}

TEST_CASE("rasr-extract reports unusable arguments and layouts", "[e2e]") {
  const Dataset d;
  const fs::path log = d.root / "err.log";
  CHECK(run(tool("rasr-extract") + " --data-root " + d.root.string() + " --split test --backbone " +
                (kData / "mast3r" / "model.pth").string() + " --out " + (d.root / "x.csv").string(),
            log) != 0);
  CHECK_THAT(read(log), Catch::Contains("test") && Catch::Contains(d.root.string()));
  CHECK(run(extract_cmd(d, d.root / "y.csv", "--num-shards 2 --shard-id 2"), log) != 0);
  CHECK_THAT(read(log), Catch::Contains("--shard-id"));
  CHECK(run(tool("rasr-extract") + " --data-root " + d.root.string() + " --backbone " +
                (d.root / "none.pth").string() + " --out " + (d.root / "z.csv").string(),
            log) != 0);
  CHECK_THAT(read(log), Catch::Contains("none.pth"));
  CHECK_FALSE(fs::exists(d.root / "z.csv"));
  CHECK(run(tool("rasr-extract") + " --help", log) == 0);
}

TEST_CASE("rasr-descriptor writes the reference's descriptor.csv byte for byte", "[e2e]") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_descriptor_tool_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  REQUIRE(run(tool("rasr-descriptor") + " --outputs " + (kData / "mast3r").string() + " --out " +
                  (dir / "descriptor.csv").string(),
              dir / "log") == 0);
  CHECK(read(dir / "descriptor.csv") == read(kData / "mast3r" / "descriptor.expected.csv"));
  for (const std::string pair : {"pair_48x64", "pair_96x128"}) {
    REQUIRE(run(tool("rasr-descriptor") + " --outputs " + (kData / "descriptor").string() + " --prefix " + pair +
                    ". --out " + (dir / (pair + ".csv")).string(),
                dir / "log") == 0);
    CHECK(read(dir / (pair + ".csv")) == read(kData / "descriptor" / (pair + ".expected.csv")));
  }
  CHECK(run(tool("rasr-descriptor") + " --outputs " + dir.string(), dir / "log") != 0);
  CHECK_THAT(read(dir / "log"), Catch::Contains("pred1_pts3d.npy"));
  fs::remove_all(dir);
}

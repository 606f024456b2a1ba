// rasr::pipeline::extract with reuse (encoder cache + one symmetric forward per unordered pair)
// against the per-pair path, on a synthetic split where every view of a scene pairs with every
// other in both orders, self-pairs included; manifest order, shards, resume, and the geometric
// heading against rasr-backbone --out + rasr-heading geometric.
#include <catch2/catch.hpp>

#include <cmath>

#include "file_helpers.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "rasr/backbone.hpp"
#include "rasr/io/manifest.hpp"
#include "rasr/io/shard_identity.hpp"
#include "rasr/pipeline/extract.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::pipeline::ExtractOptions;
using rasr::pipeline::ExtractSummary;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kBin = RASR_BIN_DIR;

using rasr_test::read;

using rasr_test::write;

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line + "\n");
  return out;
}

// A feature table's lines with the pair_wall_seconds cell blanked (the only one that may differ).
// Failure reasons are quoted when they hold commas, so the cell is found by a CSV-aware scan.
std::vector<std::string> without_timing(const fs::path& path) {
  std::vector<std::string> out;
  for (std::string line : lines(read(path))) {
    std::size_t field = 0, i = 0;
    bool quoted = false;
    for (; i < line.size() && field < 10; ++i) {
      if (line[i] == '"') quoted = !quoted;
      else if (line[i] == ',' && !quoted) ++field;
    }
    const std::size_t end = line.find_first_of(",\r", i);
    out.push_back(line.substr(0, i) + "T" + line.substr(end));
  }
  return out;
}

std::size_t index_of(const std::string& line) { return std::stoul(line.substr(0, line.find(','))); }

int run(const std::string& cmd, const fs::path& log) {
  const int status = std::system((cmd + " > " + log.string() + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Two scenes of views cut from one photograph (three of one size, so every pair of them is
// decodable; scene s2 adds a portrait crop of another working size), every ordered pair of a
// scene's views, self-pairs included, plus pairs with a missing and an undecodable image.
struct Split {
  fs::path root;
  std::size_t rows = 0;
  Split() {
    root = fs::temp_directory_path() / ("rasr_test_extract_reuse_" + std::to_string(::getpid()));
    fs::remove_all(root);
    const cv::Mat photo = cv::imread((kData / "mast3r" / "image_a.png").string());
    REQUIRE(photo.cols == 320);
    const fs::path images = root / "train_tour";
    fs::create_directories(images / "s1");
    fs::create_directories(images / "s2");
    const auto crop = [&](const std::string& name, int x, int y, int w, int h) {
      cv::imwrite((images / name).string(), photo(cv::Rect(x, y, w, h)));
    };
    crop("s1/v0.png", 0, 0, 200, 150);
    crop("s1/v1.png", 60, 40, 200, 150);
    crop("s1/v2.png", 120, 90, 200, 150);
    crop("s2/w0.png", 20, 10, 240, 180);
    crop("s2/w1.png", 80, 60, 240, 180);
    crop("s2/tall.png", 100, 20, 150, 200);
    write(images / "s2" / "broken.png", "not an image");
    int k = 0;
    const auto pair = [&](const std::string& scene, const std::string& a, const std::string& b) {
      const std::string name = fmt_index(++k);
      write(root / "train" / scene / (name + ".json"),
            "{\"image_a\": \"" + scene + "/" + a + "\", \"image_b\": \"" + scene + "/" + b +
                "\", \"heading_num\": " + std::to_string(4 * k) + ", \"range_num\": " + std::to_string(-k / 2.0) + "}");
      ++rows;
    };
    for (const char* a : {"v0.png", "v1.png", "v2.png"})
      for (const char* b : {"v0.png", "v1.png", "v2.png"}) pair("s1", a, b);
    for (const char* a : {"w0.png", "w1.png", "tall.png"})
      for (const char* b : {"w0.png", "w1.png", "tall.png"}) pair("s2", a, b);
    pair("s2", "w0.png", "missing.png");
    pair("s2", "broken.png", "w1.png");
    pair("s2", "w1.png", "broken.png");
  }
  ~Split() { fs::remove_all(root); }
  static std::string fmt_index(int k) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%04d", k);
    return buf;
  }
};

const rasr::backbone::Mast3r& model() {
  static const rasr::backbone::Mast3r m = [] {
    rasr::backbone::set_threads(1);  // one thread: OpenMP spinning on a busy 2-core machine is far slower
    return rasr::backbone::Mast3r::load(kData / "mast3r" / "model.pth");
  }();
  return m;
}

ExtractOptions options(const Split& s, const fs::path& out) {
  ExtractOptions o;
  o.data_root = s.root;
  o.split = "train";
  o.out = out;
  o.image_size = 128;
  o.threads = 1;  // one thread, as model() chose: the call's own count (0 would be all cores)
  o.flush_every = 3;
  o.progress = false;
  return o;
}

}  // namespace

TEST_CASE("extract: reuse gives the per-pair table byte for byte, with far fewer backbone passes", "[extract]") {
  const Split s;
  const fs::path work = s.root / "work";
  ExtractOptions plain = options(s, work / "plain.csv");
  plain.reuse = false;
  plain.heading_out = work / "plain_heading.csv";
  const ExtractSummary p = rasr::pipeline::extract(plain, &model());
  ExtractOptions reused = options(s, work / "reuse.csv");
  reused.heading_out = work / "reuse_heading.csv";
  const ExtractSummary r = rasr::pipeline::extract(reused, &model());

  const std::vector<std::string> want = without_timing(plain.out);
  REQUIRE(want.size() == s.rows + 1);
  CHECK(without_timing(reused.out) == want);
  CHECK(read(*reused.heading_out) == read(*plain.heading_out));
  CHECK(read(reused.out) != read(plain.out));  // the timings are real
  CHECK_FALSE(fs::exists(work / "reuse.csv.pending"));
  CHECK_FALSE(fs::exists(work / "reuse.csv.partial"));

  // 21 rows: 18 pairs of views, 1 missing image, 2 with the undecodable one; 5 pairs mix the
  // portrait view with a landscape one (a working-size mismatch).
  CHECK(p.total_pairs == 21);
  CHECK(p.written == 21);
  CHECK(p.failed == 3 + 4);
  CHECK(r.failed == p.failed);
  CHECK(r.failed_indices == p.failed_indices);
  CHECK(r.self_pairs == 6);
  // Per-pair: two encoder and two decoder passes per decodable pair (18 - 4 mismatched).
  CHECK(p.encoder_runs == 2 * 14);
  CHECK(p.direction_runs == 2 * 14);
  // Reuse: each readable view once; decoders: s1's 3 self-pairs and 3 unordered pairs (both
  // directions), s2's 3 self-pairs and {w0, w1}. Mismatched and unreadable pairs take the
  // per-pair path, which fails before any backbone work.
  CHECK(r.encoder_runs == 6);
  CHECK(r.direction_runs == (3 + 2 * 3) + (3 + 2));
  CHECK(r.cache_peak_bytes == 6 * 6 * 8 * (32 + 16) * sizeof(float));

  // Failed rows keep their reasons (identical in both tables, checked above).
  const std::string table = read(reused.out);
  CHECK_THAT(table, Catch::Contains("record:InputError:could not resolve image s2/missing.png"));
  CHECK_THAT(table, Catch::Contains("prepare:InputError:") && Catch::Contains("broken.png"));
  CHECK_THAT(table, Catch::Contains("forward:InvalidArgument:") && Catch::Contains("differ in size"));
  CHECK_THAT(read(*reused.heading_out), Catch::Contains(",nan\r\n"));

  // With a cache too small for one entry every image is encoded each time it is needed.
  ExtractOptions tiny = options(s, work / "tiny.csv");
  tiny.cache_mb = 0;
  const ExtractSummary t = rasr::pipeline::extract(tiny, &model());
  CHECK(without_timing(tiny.out) == want);
  CHECK(t.cache_peak_bytes == 0);
  CHECK(t.encoder_runs > r.encoder_runs);
}

TEST_CASE("extract: a manifest gives the order, shards keep scenes whole, resume continues", "[extract]") {
  const Split s;
  const fs::path work = s.root / "work";
  ExtractOptions walk = options(s, work / "walk.csv");
  walk.heading_out = work / "walk_heading.csv";
  rasr::pipeline::extract(walk, &model());
  std::map<std::size_t, std::string> line_of, heading_of;
  const std::vector<std::string> walk_lines = without_timing(walk.out);
  for (std::size_t i = 1; i < walk_lines.size(); ++i) line_of[index_of(walk_lines[i])] = walk_lines[i];
  const std::vector<std::string> walk_heading = lines(read(*walk.heading_out));
  for (std::size_t i = 1; i < walk_heading.size(); ++i) heading_of[index_of(walk_heading[i])] = walk_heading[i];

  // The manifest of the walk, with the rows in another order: the scenes interleave.
  std::vector<rasr::io::PairRecord> records = rasr::io::manifest_from_split(s.root / "train");
  REQUIRE(records.size() == s.rows);
  std::vector<rasr::io::PairRecord> shuffled;
  for (std::size_t i = 0; i < records.size(); ++i) shuffled.push_back(records[(i * 8) % records.size()]);
  const fs::path manifest = work / "manifest.csv";
  rasr::io::write_manifest(manifest, shuffled);
  ExtractOptions m = options(s, work / "manifest_table.csv");
  m.manifest = manifest;
  m.heading_out = work / "manifest_heading.csv";
  rasr::pipeline::extract(m, &model());
  const std::vector<std::string> got = without_timing(m.out), got_heading = lines(read(*m.heading_out));
  REQUIRE(got.size() == s.rows + 1);
  CHECK(got[0] == walk_lines[0]);
  CHECK(got_heading[0] == walk_heading[0]);
  for (std::size_t i = 0; i < shuffled.size(); ++i) {
    INFO("manifest row " << i);
    CHECK(got[i + 1] == line_of[shuffled[i].manifest_index]);
    CHECK(got_heading[i + 1] == heading_of[shuffled[i].manifest_index]);
  }

  // Two shards: whole scenes (s1 holds 9 rows, s2 12: s1's middle falls in shard 0, s2's in 1),
  // each in manifest order; together the single-process table.
  std::vector<std::string> joined = {got[0]};
  std::vector<std::set<std::string>> scenes(2);
  for (long long k = 0; k < 2; ++k) {
    ExtractOptions shard = m;
    shard.out = work / ("shard_" + std::to_string(k) + ".csv");
    shard.heading_out.reset();
    shard.num_shards = 2;
    shard.shard_id = k;
    const ExtractSummary sum = rasr::pipeline::extract(shard, &model());
    CHECK(sum.shard_rows == (k == 0 ? 9u : 12u));
    const std::vector<std::string> part = without_timing(shard.out);
    CHECK(part[0] == got[0]);
    for (std::size_t i = 1; i < part.size(); ++i) scenes[k].insert(part[i].substr(part[i].find(',') + 1, 2));
    joined.insert(joined.end(), part.begin() + 1, part.end());
  }
  CHECK(scenes[0] == std::set<std::string>{"s1"});
  CHECK(scenes[1] == std::set<std::string>{"s2"});
  // Each shard's identity: the same split (shard count, pair count, pair-list digest: that of the
  // manifest's pairs in its order), its own id and row count; an unsharded table has none.
  rasr::io::PairListDigest digest;
  for (const auto& r : shuffled) digest.add(r.manifest_index, r.scene_id, r.pair_id, r.json_rel_path);
  const std::string pair_list = digest.hex();
  for (long long k = 0; k < 2; ++k) {
    const auto id = rasr::io::read_shard_identity(work / ("shard_" + std::to_string(k) + ".csv"));
    REQUIRE(id);
    CHECK(id->num_shards == 2);
    CHECK(id->shard_id == k);
    CHECK(id->total_pairs == s.rows);
    CHECK(id->shard_rows == (k == 0 ? 9u : 12u));
    CHECK(id->pair_list_sha256 == pair_list);
  }
  CHECK_FALSE(rasr::io::read_shard_identity(m.out));
  std::vector<std::string> expected_order = got;
  // Shard 0's rows, then shard 1's, each in manifest order.
  std::stable_partition(expected_order.begin() + 1, expected_order.end(),
                        [](const std::string& l) { return l.find(",s1,") != std::string::npos; });
  CHECK(joined == expected_order);

  // A partial run (--limit) and a resumed one give the whole table.
  ExtractOptions part = m;
  part.out = work / "part.csv";
  part.heading_out = work / "part_heading.csv";
  part.limit = 5;
  CHECK(rasr::pipeline::extract(part, &model()).written == 5);
  CHECK(without_timing(part.out).size() == 6);
  part.limit = 0;
  part.resume = true;
  const ExtractSummary rest = rasr::pipeline::extract(part, &model());
  CHECK(rest.already == 5);
  CHECK(rest.written == s.rows - 5);
  CHECK(without_timing(part.out) == got);
  CHECK(read(*part.heading_out) == read(*m.heading_out));

  // Resume after a crash: the table has its header, three rows and a torn line; two rows that
  // come later in manifest order wait in .pending (the second one torn).
  const std::string full = read(m.out), full_heading = read(*m.heading_out);
  const std::vector<std::string> full_lines = lines(full);
  const fs::path resumed = work / "resumed.csv";
  write(work / "resumed.csv.partial", full_lines[0] + full_lines[1] + full_lines[2] + full_lines[3] + "12,s");
  write(work / "resumed.csv.pending", full_lines[9] + full_lines[7].substr(0, 30));
  ExtractOptions again = m;
  again.out = resumed;
  again.heading_out = work / "resumed_heading.csv";
  again.resume = true;
  const ExtractSummary sum = rasr::pipeline::extract(again, &model());
  CHECK(sum.already == 3);
  CHECK(sum.written == s.rows);  // the headings were all missing: every row is computed again
  CHECK(without_timing(resumed) == got);
  CHECK(read(resumed).substr(0, full_lines[0].size() + full_lines[1].size()) ==
        full_lines[0] + full_lines[1]);  // untouched
  CHECK(read(resumed).find(full_lines[9]) != std::string::npos);  // the waiting row, as it was
  CHECK(read(*again.heading_out) == full_heading);
  CHECK_FALSE(fs::exists(work / "resumed.csv.pending"));
  // Resuming the finished tables computes nothing.
  const std::string finished = read(resumed);
  const ExtractSummary none = rasr::pipeline::extract(again, &model());
  CHECK(none.written == 0);
  CHECK(none.encoder_runs == 0);
  CHECK(read(resumed) == finished);
}

TEST_CASE("rasr-extract --heading-out equals rasr-backbone --out + rasr-heading geometric", "[extract]") {
  const Split s;
  const fs::path work = s.root / "work";
  fs::create_directories(work);
  const fs::path model_path = kData / "mast3r" / "model.pth";
  const std::string extract = (kBin / "rasr-extract").string() + " --data-root " + s.root.string() +
                              " --backbone " + model_path.string() + " --image-size 128 --threads 1 --out " +
                              (work / "f.csv").string() + " --heading-out " + (work / "h.csv").string();
  REQUIRE(run(extract, work / "extract.log") == 0);
  INFO(read(work / "extract.log"));
  CHECK_THAT(read(work / "extract.log"), Catch::Contains("cache peak"));
  const std::vector<std::string> heading = lines(read(work / "h.csv"));
  REQUIRE(heading.size() == s.rows + 1);
  // heading_pred, then the pose fit's signed distance (a real number on this pair: v0 -> v1).
  CHECK_THAT(heading[0], Catch::EndsWith(",heading_pred,distance_geo\r\n"));
  const std::string row1 = heading[2];
  const double distance_geo = std::stod(row1.substr(row1.rfind(',') + 1));
  CHECK(std::isfinite(distance_geo));
  CHECK(distance_geo != 0.0);

  // Rows 0 (v0 -> v0, a self-pair), 1 (v0 -> v1) and 3 (v1 -> v0) through the dump path.
  std::string manifest = "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,pointmaps\n";
  const std::vector<std::pair<int, std::pair<std::string, std::string>>> pairs = {
      {0, {"v0", "v0"}}, {1, {"v0", "v1"}}, {3, {"v1", "v0"}}};
  std::string expected = heading[0];
  for (const auto& [row, views] : pairs) {
    const fs::path dump = work / ("dump" + std::to_string(row));
    const fs::path a = s.root / "train_tour" / "s1" / (views.first + ".png");
    const fs::path b = s.root / "train_tour" / "s1" / (views.second + ".png");
    REQUIRE(run((kBin / "rasr-backbone").string() + " --quiet --threads 1 --image-size 128 --backbone " +
                    model_path.string() + " --current " + a.string() + " --goal " + b.string() + " --out " +
                    dump.string(),
                work / "backbone.log") == 0);
    const std::string name = Split::fmt_index(row + 1);
    manifest += std::to_string(row) + ",s1," + name + ",s1/" + name + ".json,s1/" + views.first + ".png,s1/" +
                views.second + ".png," + dump.string() + "\n";
    expected += heading[row + 1];
  }
  write(work / "pointmaps.csv", manifest);
  REQUIRE(run((kBin / "rasr-heading").string() + " --quiet geometric --manifest " + (work / "pointmaps.csv").string() +
                  " --out " + (work / "geometric.csv").string(),
              work / "heading.log") == 0);
  CHECK(read(work / "geometric.csv") == expected);

  // The flags: --manifest with --no-reuse gives the same rows.
  rasr::io::write_manifest(work / "m.csv", rasr::io::manifest_from_split(s.root / "train"));
  REQUIRE(run((kBin / "rasr-extract").string() + " --manifest " + (work / "m.csv").string() + " --image-root " +
                  (s.root / "train_tour").string() + " --backbone " + model_path.string() +
                  " --image-size 128 --threads 1 --no-reuse --cache-mb 16 --out " + (work / "g.csv").string(),
              work / "extract2.log") == 0);
  CHECK(without_timing(work / "g.csv") == without_timing(work / "f.csv"));
  CHECK(run((kBin / "rasr-extract").string() + " --help", work / "help.log") == 0);
  CHECK_THAT(read(work / "help.log"), Catch::Contains("--cache-mb") && Catch::Contains("--no-reuse") &&
                                          Catch::Contains("--heading-out") && Catch::Contains("whole"));
}

TEST_CASE("extract: a backbone LibTorch rejects fails each pair with the translated error, in both paths",
          "[extract]") {
  const Split s;
  auto config = model().config();
  config.enc_num_heads = 3;  // 32 channels in 3 heads: LibTorch's view() throws a c10::Error
  const rasr::backbone::Mast3r broken = rasr::backbone::Mast3r::random(config);
  std::vector<std::vector<std::string>> tables;
  for (const bool reuse : {false, true}) {
    ExtractOptions o = options(s, s.root / "work" / (reuse ? "reuse.csv" : "plain.csv"));
    o.reuse = reuse;
    const ExtractSummary r = rasr::pipeline::extract(o, &broken);
    CHECK(r.written == 21);
    CHECK(r.valid == 0);
    const std::string table = read(o.out);
    // Each decodable pair names the member, the image's shape and LibTorch's own text.
    CHECK_THAT(table, Catch::Contains("forward:DependencyError:backbone::Mast3r::encode: image (1, 3, 96, 128): "
                                      "LibTorch (c10::Error): ") &&
                          Catch::Contains("must match the size of tensor b"));
    CHECK_THAT(table, Catch::Contains("prepare:InputError:") && Catch::Contains("broken.png"));
    tables.push_back(without_timing(o.out));
  }
  CHECK(tables[0] == tables[1]);
}

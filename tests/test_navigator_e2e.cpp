// End to end: two PNG images -> rasr::Navigator -> command, checked against the same pairs run
// through the separate tools (rasr-extract -> rasr-heads; rasr-backbone -> rasr-heading;
// rasr-calibrate) and against the reference fixtures of the backbone pair.
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/descriptor.hpp"
#include "rasr/heading_estimators.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/format.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/formats/npy.hpp"
#include "rasr/navigator/navigator.hpp"
#include "rasr/io/result_txt.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kData = RASR_TEST_DATA;
const fs::path kBin = RASR_BIN_DIR;

const std::vector<fs::path>& fixture_heads() {
  static const std::vector<fs::path> heads = {kData / "heads" / "hierarchical.pt", kData / "heads" / "specialist.pt",
                                              kData / "heads" / "bucket_hybrid.pt", kData / "heads" / "public_mlp.pt"};
  return heads;
}

rasr::NavigatorConfig fixture_config() {
  rasr::NavigatorConfig c;
  c.backbone = kData / "mast3r" / "model.pth";
  c.heads = fixture_heads();
  c.image_size = 128;
  c.threads = 2;
  return c;
}

std::string fixed(double v, int precision) {
  char buf[rasr::io::kFixedChars];
  return std::string(buf, rasr::io::format_fixed(buf, v, precision));
}

// Runs a tool; its output goes to a log that is shown when it fails.
void run(const std::string& command) {
  const fs::path log = fs::temp_directory_path() / ("rasr_test_navigator_e2e_" + std::to_string(::getpid()) + ".log");
  const int rc = std::system((command + " > '" + log.string() + "' 2>&1").c_str());
  std::ifstream in(log);
  const std::string output((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  INFO(command << "\n" << output);
  REQUIRE(rc == 0);
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

std::vector<std::string> lines_of(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    out.push_back(line);
  }
  return out;
}

// Column `name` of a CSV file, every row, as text.
std::vector<std::string> column(const fs::path& file, const std::string& name) {
  rasr::io::CsvReader csv(file);
  const std::size_t c = csv.require_column(name);
  std::vector<std::string> out;
  while (csv.next()) out.emplace_back(csv.field(c));
  return out;
}

struct Pair {
  std::string a, b;
};

}  // namespace

TEST_CASE("navigator end to end: identical to the separate tools", "[navigator][e2e]") {
  const fs::path work = fs::temp_directory_path() / ("rasr_test_navigator_e2e_" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work);
  const fs::path images = kData / "mast3r";
  // Both orders and a self-pair (same image id: the calibration's rule gives 0, 0).
  const std::vector<Pair> pairs = {{"image_a.png", "image_b.png"}, {"image_b.png", "image_a.png"},
                                   {"image_a.png", "image_a.png"}};

  // 1. The tools, one stage at a time. rasr-extract reads a PairUAV layout:
  // <root>/train/<scene>/<pair>.json naming the images (found by name under --image-root).
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const fs::path json = work / "data" / "train" / "scene0" / ("p" + std::to_string(i) + ".json");
    fs::create_directories(json.parent_path());
    std::ofstream(json) << nlohmann::json{{"image_a", pairs[i].a}, {"image_b", pairs[i].b}, {"heading_num", 0},
                                          {"range_num", 0}}
                               .dump();
  }
  run((kBin / "rasr-extract").string() + " --data-root " + q(work / "data") + " --split train --image-root " +
      q(images) + " --backbone " + q(kData / "mast3r" / "model.pth") + " --image-size 128 --threads 2 --out " +
      q(work / "features.csv") + " 2>&1");
  REQUIRE(column(work / "features.csv", "image_a") == std::vector<std::string>{"image_a.png", "image_b.png", "image_a.png"});
  REQUIRE(column(work / "features.csv", "is_valid") == std::vector<std::string>(3, "True"));

  // The geometric heading needs the point maps: rasr-backbone dumps them per pair, and the
  // manifest for rasr-heading carries the feature table's metadata columns.
  const std::vector<std::string> meta = {"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a", "image_b"};
  std::vector<std::vector<std::string>> meta_values;
  for (const auto& m : meta) meta_values.push_back(column(work / "features.csv", m));
  std::string manifest;
  for (const auto& m : meta) manifest += m + ",";
  manifest += "pointmaps\r\n";
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const std::string dump = "dump" + std::to_string(i);
    run((kBin / "rasr-backbone").string() + " --quiet --threads 2 --image-size 128 --backbone " +
        q(kData / "mast3r" / "model.pth") + " --current " + q(images / pairs[i].a) + " --goal " +
        q(images / pairs[i].b) + " --out " + q(work / dump));
    for (std::size_t m = 0; m < meta.size(); ++m) manifest += meta_values[m][i] + ",";
    manifest += dump + "\r\n";
  }
  std::ofstream(work / "pairs.csv", std::ios::binary) << manifest;

  std::string heads_cmd = (kBin / "rasr-heads").string() + " --threads 1 --features " + q(work / "features.csv");
  for (const auto& h : fixture_heads()) heads_cmd += " --model " + q(h);
  run(heads_cmd + " --out " + q(work / "heads"));
  run((kBin / "rasr-heading").string() + " --quiet geometric --manifest " + q(work / "pairs.csv") + " --out " +
      q(work / "heading_predictions.csv"));
  std::string cal_cmd = (kBin / "rasr-calibrate").string() + " --quiet --heads";
  std::vector<fs::path> head_csvs;
  for (const auto& h : fixture_heads()) {
    head_csvs.push_back(work / "heads" / rasr::io::head_output_file(rasr::io::head_name(h)));
    cal_cmd += " " + q(head_csvs.back());
  }
  run(cal_cmd + " --heading " + q(work / "heading_predictions.csv") + " --out " + q(work / "calibrated"));
  const auto result = lines_of(work / "calibrated" / "result.txt");
  REQUIRE(result.size() == pairs.size());

  // 2. The Navigator on the same files.
  const rasr::Navigator nav(fixture_config());
  const auto headings = column(work / "heading_predictions.csv", "heading_pred");
  const auto distances = column(work / "heading_predictions.csv", "distance_geo");
  std::vector<std::vector<std::string>> candidates;
  for (const auto& f : head_csvs) candidates.push_back(column(f, "range_pred"));
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    INFO("pair " << pairs[i].a << " -> " << pairs[i].b);
    rasr::NavigationTrace trace;
    const rasr::Command cmd = nav.navigate(images / pairs[i].a, images / pairs[i].b, &trace);
    // The command, byte for byte as the packager prints it.
    CHECK(rasr::io::format_result_line(cmd.heading_deg, cmd.distance_m) == result[i]);
    if (pairs[i].a == pairs[i].b) {
      CHECK(trace.calibration.self_pair);
      CHECK(result[i] == "0.000000 0.000000");
      continue;
    }
    // And every intermediate the files carry.
    REQUIRE(trace.candidates.size() == 4);
    for (std::size_t h = 0; h < 4; ++h) CHECK(fixed(trace.candidates[h], 6) == candidates[h][i]);
    CHECK(fixed(trace.phi, 6) == headings[i]);
    // The geometric distance of the same fits (rasr::pair_features on both paths).
    CHECK(fixed(trace.geometric.distance_geo, 6) == distances[i]);
    CHECK(trace.geometric.distance_geo != 0.0);
  }

  // 3. rasr-run prints the same command.
  std::string run_cmd = (kBin / "rasr-run").string() + " --image-size 128 --threads 2 --backbone " +
                        q(kData / "mast3r" / "model.pth") + " --current " + q(images / pairs[0].a) + " --goal " +
                        q(images / pairs[0].b) + " --out " + q(work / "run.json") + " --heads";
  for (const auto& h : fixture_heads()) run_cmd += " " + q(h);
  run(run_cmd);
  std::ifstream in(work / "run.json");
  const auto json = nlohmann::json::parse(in);
  const auto parts = result[0].find(' ');
  CHECK(fixed(json.at("heading_deg").get<double>(), 6) == result[0].substr(0, parts));
  CHECK(fixed(json.at("distance_m").get<double>(), 6) == result[0].substr(parts + 1));
  CHECK_FALSE(json.contains("candidates"));  // only with --verbose
}

TEST_CASE("navigator end to end: close to the reference backbone outputs", "[navigator][e2e]") {
  // The fixture holds the reference's preprocessed inputs, outputs and descriptor for this pair.
  // Our preprocessing agrees to one 8-bit level and the backbone to ~1e-4, so the candidates
  // and phi agree closely (not bitwise) with those computed from the reference arrays.
  const rasr::Navigator nav(fixture_config());
  rasr::NavigationTrace trace;
  nav.navigate(kData / "mast3r" / "image_a.png", kData / "mast3r" / "image_b.png", &trace);

  rasr::io::CsvReader expected(kData / "mast3r" / "descriptor.expected.csv");
  std::vector<std::string> names;
  std::vector<double> values;
  while (expected.next()) {
    names.emplace_back(expected.field(0));
    double v = 0;
    if (!rasr::io::try_parse_double(expected.field(1), v)) v = std::nan("");
    values.push_back(v);
  }
  for (std::size_t h = 0; h < 4; ++h) {
    const auto head = rasr::io::load_distance_head(fixture_heads()[h]);
    const auto index = rasr::heads::map_features(head.feature_names(), names, "descriptor.expected.csv");
    std::vector<float> row;
    for (auto i : index) row.push_back(std::isfinite(values[static_cast<std::size_t>(i)]) ? static_cast<float>(values[static_cast<std::size_t>(i)]) : 0.0f);
    const double reference = head.predict_one(row);
    INFO("head " << head.name());
    CHECK(trace.candidates[h] == Approx(reference).margin(1e-3));  // observed: <= 1.1e-5 m
  }
  const auto p1 = rasr::formats::read_npy_float(kData / "mast3r" / "pred1_pts3d.npy");
  const auto p2 = rasr::formats::read_npy_float(kData / "mast3r" / "pred2_pts3d_in_other_view.npy");
  const auto c1 = rasr::formats::read_npy_float(kData / "mast3r" / "pred1_conf.npy");
  const auto c2 = rasr::formats::read_npy_float(kData / "mast3r" / "pred2_conf.npy");
  const auto geo = rasr::heading::geometric_heading(p1, p2, c1, c2);
  CHECK(std::abs(rasr::wrap180(trace.phi - geo.heading_deg)) < 1e-3);  // observed: 6e-6 degrees
}

namespace {

std::vector<nlohmann::json> json_lines(const fs::path& file) {
  std::vector<nlohmann::json> out;
  for (const auto& line : lines_of(file))
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

// Copies `from` into `dir` as `name` the way a camera writer should: a dot-name, then a rename.
void drop_frame(const fs::path& from, const fs::path& dir, const std::string& name) {
  fs::copy_file(from, dir / ("." + name), fs::copy_options::overwrite_existing);
  fs::rename(dir / ("." + name), dir / name);
}

}  // namespace

TEST_CASE("rasr-run: many frames per goal, in order, and a watched folder until SIGINT", "[navigator][e2e][goal]") {
  const fs::path work = fs::temp_directory_path() / ("rasr_test_navigator_e2e_frames_" + std::to_string(::getpid()));
  fs::remove_all(work);
  fs::create_directories(work / "frames");
  const fs::path a = kData / "mast3r" / "image_a.png", b = kData / "mast3r" / "image_b.png";
  const rasr::Navigator nav(fixture_config());
  const rasr::Command expected = nav.navigate(a, b);

  std::vector<std::string> args = {(kBin / "rasr-run").string(), "--image-size", "128", "--threads", "2",
                                   "--backbone", (kData / "mast3r" / "model.pth").string(), "--goal", b.string()};
  args.push_back("--heads");
  for (const auto& h : fixture_heads()) args.push_back(h.string());
  auto command_line = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += q(x) + " ";
    return s;
  };

  // A list of frames: one line each, in order; the goal itself is the self-pair (0, 0).
  run(command_line(args) + "--current " + q(a) + " --current " + q(b) + " --current " + q(a) + " --out " +
      q(work / "frames.jsonl"));
  const auto lines = json_lines(work / "frames.jsonl");
  REQUIRE(lines.size() == 3);
  for (int i : {0, 2}) {
    CHECK(lines[i].at("current") == a.string());
    CHECK(fixed(lines[i].at("heading_deg").get<double>(), 6) == fixed(expected.heading_deg, 6));
    CHECK(fixed(lines[i].at("distance_m").get<double>(), 6) == fixed(expected.distance_m, 6));
  }
  CHECK(lines[1].at("current") == b.string());
  CHECK(lines[1].at("distance_m").get<double>() == 0.0);
  CHECK(lines[1].at("status") == "same_view");

  // A different picture under the goal's file name (a camera that restarted its numbering) runs
  // the model; the dataset's name rule (--same-view name) would call it the goal.
  fs::create_directories(work / "renamed");
  fs::copy_file(a, work / "renamed" / b.filename(), fs::copy_options::overwrite_existing);
  run(command_line(args) + "--current " + q(work / "renamed" / b.filename()) + " --out " + q(work / "renamed.jsonl"));
  const auto renamed = json_lines(work / "renamed.jsonl");
  REQUIRE(renamed.size() == 1);
  CHECK(renamed[0].at("status") != "same_view");
  CHECK(fixed(renamed[0].at("distance_m").get<double>(), 6) == fixed(expected.distance_m, 6));
  run(command_line(args) + "--same-view name --current " + q(work / "renamed" / b.filename()) + " --out " +
      q(work / "by_name.jsonl"));
  CHECK(json_lines(work / "by_name.jsonl").at(0).at("status") == "same_view");

  // A watched folder: one frame there before the start (--existing), one dropped later.
  const fs::path frames = work / "frames", out = work / "watch.jsonl";
  drop_frame(a, frames, "f001.png");
  std::vector<std::string> watch = args;
  for (const char* x : {"--watch", "", "--existing", "--poll-ms", "50", "--out", ""}) watch.emplace_back(x);
  watch[watch.size() - 6] = frames.string();
  watch.back() = out.string();
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& x : watch) argv.push_back(x.data());
    argv.push_back(nullptr);
    const int null = ::open("/dev/null", O_WRONLY);
    dup2(null, STDOUT_FILENO);
    execv(argv[0], argv.data());
    _exit(127);
  }
  auto wait_for_lines = [&](std::size_t n) {
    for (int i = 0; i < 1200; ++i) {  // up to 2 minutes on a loaded machine
      if (fs::exists(out) && json_lines(out).size() >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  };
  const bool first = wait_for_lines(1);
  // One frame at a time: a frame renamed in within the clock tick of its last write has
  // ctime == mtime and waits two polls, so two frames dropped together may finish out of order.
  if (first) drop_frame(b, frames, "f002.png");  // the goal's pixels under another name: same_view
  const bool second = first && wait_for_lines(2);
  if (second) drop_frame(a, frames, "f003.png");
  const bool all = second && wait_for_lines(3);
  kill(pid, SIGINT);
  int status = 0;
  REQUIRE(waitpid(pid, &status, 0) == pid);
  REQUIRE(first);
  REQUIRE(all);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  const auto watched = json_lines(out);
  REQUIRE(watched.size() == 3);
  CHECK(watched[0].at("current") == (frames / "f001.png").string());
  CHECK(fixed(watched[0].at("distance_m").get<double>(), 6) == fixed(expected.distance_m, 6));
  CHECK(fixed(watched[0].at("heading_deg").get<double>(), 6) == fixed(expected.heading_deg, 6));
  CHECK(watched[1].at("current") == (frames / "f002.png").string());
  CHECK(watched[1].at("status") == "same_view");
  CHECK(watched[2].at("current") == (frames / "f003.png").string());
  CHECK(fixed(watched[2].at("distance_m").get<double>(), 6) == fixed(expected.distance_m, 6));
}

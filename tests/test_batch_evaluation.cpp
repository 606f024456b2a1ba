#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rasr/error.hpp"
#include "rasr/batch/evaluation.hpp"
#include "rasr/metrics.hpp"
#include "rasr/io/result_txt.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {
fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_eval_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}
using rasr_test::write;
std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
std::string pair_json(double heading, double range) {
  return "{\"image_a\": \"a.jpeg\", \"image_b\": \"b.jpeg\", \"heading_num\": " + std::to_string(heading) +
         ", \"range_num\": " + std::to_string(range) + "}";
}
}  // namespace

TEST_CASE("per-pair errors: relative with a 0.5 floor, headings the short way round") {
  CHECK(rasr::distance_relative_error(12.0, 10.0) == Approx(0.2));
  CHECK(rasr::distance_relative_error(0.5, 0.0) == Approx(1.0));      // floor
  CHECK(rasr::distance_relative_error(-10.0, 10.0) == Approx(2.0));   // signed distances
  CHECK(rasr::distance_relative_error(1.0, 0.0, 2.0) == Approx(0.5)); // custom floor
  CHECK(rasr::heading_abs_difference(179.0, -179.0) == Approx(2.0));
  CHECK(rasr::heading_abs_difference(-170.0, 170.0) == Approx(20.0));
  CHECK(rasr::angle_relative_error(10.0, 0.0) == Approx(20.0));
  CHECK(rasr::angle_relative_error(-176.0, 180.0) == Approx(4.0 / 180.0));
}

TEST_CASE("accumulated metrics and final score") {
  rasr::MetricsAccumulator acc;
  acc.add(40.0, 10.0, 40.0, 12.5);  // d: 2.5/12.5 = 0.2, h: 0
  acc.add(-90.0, 0.0, -80.0, 0.0);  // d: 0, h: 10/80
  const auto m = acc.result();
  CHECK(m.count == 2);
  CHECK(m.distance_rel_error == Approx(0.1));
  CHECK(m.angle_rel_error == Approx(0.0625));
  CHECK(m.final_score == Approx((0.1 + 0.0625) / 2));
  CHECK(m.distance_mae_m == Approx(1.25));
  CHECK(m.heading_mae_deg == Approx(5.0));
  CHECK(rasr::MetricsAccumulator().result().count == 0);
}

TEST_CASE("ground truth from a PairUAV JSON directory follows the challenge order") {
  const fs::path dir = fresh_dir("json");
  // Scene and file names are compared as strings first: scene10 < scene2, 10.json < 9.json.
  write(dir / "scene2" / "9.json", pair_json(40, -5));
  write(dir / "scene2" / "10.json", pair_json(-36, 4.5));
  write(dir / "scene10" / "1.json", pair_json(0, 0));
  const auto labels = rasr::batch::load_ground_truth(dir);
  REQUIRE(labels.size() == 3);
  CHECK(labels[0].heading_deg == 0.0);
  CHECK(labels[1].heading_deg == -36.0);
  CHECK(labels[1].distance_m == 4.5);
  CHECK(labels[2].heading_deg == 40.0);
  write(dir / "scene3" / "x.json", "{\"image_a\": \"a\", \"image_b\": \"b\"}");
  CHECK_THROWS_WITH(rasr::batch::load_ground_truth(dir), Catch::Contains("x.json"));
  fs::remove_all(dir);
}

TEST_CASE("ground truth from CSV, result.txt parsing and their errors") {
  const fs::path dir = fresh_dir("csv");
  write(dir / "truth.csv", "pair_id,heading_num,range_num\np0,40,-5\np1,-36,4.5\n");
  write(dir / "result.txt", "40.000000 -5.000000\n-20.000000 4.500000\n");
  const auto m = rasr::batch::evaluate(rasr::io::load_result_txt(dir / "result.txt"), rasr::batch::load_ground_truth(dir / "truth.csv"));
  CHECK(m.count == 2);
  CHECK(m.distance_rel_error == 0.0);
  CHECK(m.angle_rel_error == Approx((16.0 / 36.0) / 2));

  write(dir / "short.txt", "40.000000 -5.000000\n");
  CHECK_THROWS_WITH(rasr::batch::evaluate(rasr::io::load_result_txt(dir / "short.txt"), rasr::batch::load_ground_truth(dir / "truth.csv")),
                    Catch::Contains("1 predictions but 2 labels") && Catch::Contains("line 2"));
  write(dir / "bad.txt", "40.000000 -5.000000\n40.0,1.0\n");
  CHECK_THROWS_WITH(rasr::io::load_result_txt(dir / "bad.txt"), Catch::Contains("bad.txt, line 2") && Catch::Contains("40.0,1.0"));
  write(dir / "nolabel.csv", "pair_id,heading_num\np0,40\n");
  CHECK_THROWS_WITH(rasr::batch::load_ground_truth(dir / "nolabel.csv"), Catch::Contains("missing column 'range_num'"));
  fs::remove_all(dir);
}

TEST_CASE("rasr-eval prints the metrics as JSON and honours the floors") {
  const fs::path dir = fresh_dir("tool");
  write(dir / "truth.csv", "heading_num,range_num\n0,0\n");
  write(dir / "result.txt", "1.000000 1.000000\n");
  const std::string tool = std::string(RASR_BIN_DIR) + "/rasr-eval";
  REQUIRE(std::system((tool + " --result " + (dir / "result.txt").string() + " --truth " + (dir / "truth.csv").string() +
                       " --out " + (dir / "m.json").string() + " > " + (dir / "stdout.json").string())
                          .c_str()) == 0);
  const std::string json = slurp(dir / "m.json");
  CHECK_THAT(json, Catch::Contains("\"distance_rel_error\": 2,") && Catch::Contains("\"angle_rel_error\": 2,") &&
                       Catch::Contains("\"final_score\": 2,") && Catch::Contains("\"count\": 1"));
  CHECK(slurp(dir / "stdout.json") == json);
  REQUIRE(std::system((tool + " --distance-floor 2 --angle-floor 4 --result " + (dir / "result.txt").string() + " --truth " +
                       (dir / "truth.csv").string() + " > " + (dir / "floor.json").string())
                          .c_str()) == 0);
  CHECK_THAT(slurp(dir / "floor.json"), Catch::Contains("\"distance_rel_error\": 0.5,") && Catch::Contains("\"angle_rel_error\": 0.25,"));
  fs::remove_all(dir);
}

TEST_CASE("rasr-eval refuses what cannot be scored, and never writes nan into its report") {
  const fs::path dir = fresh_dir("refused");
  const std::string tool = std::string(RASR_BIN_DIR) + "/rasr-eval";
  auto run = [&](const std::string& result, const std::string& truth) {
    write(dir / "result.txt", result);
    write(dir / "truth.csv", truth);
    fs::remove(dir / "m.json");
    const int status = std::system((tool + " --result " + (dir / "result.txt").string() + " --truth " +
                                    (dir / "truth.csv").string() + " --out " + (dir / "m.json").string() + " > " +
                                    (dir / "stdout.txt").string() + " 2> " + (dir / "stderr.txt").string())
                                       .c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  // An empty result against a header-only truth: no pairs, no score (a mean of nothing read 0).
  CHECK(run("", "heading_num,range_num\n") == 1);
  CHECK_THAT(slurp(dir / "stderr.txt"), Catch::Contains("rasr-eval: error: ") && Catch::Contains("result.txt: empty"));
  CHECK_FALSE(fs::exists(dir / "m.json"));
  CHECK(run("1.0 2.0\n", "heading_num,range_num\n") == 1);
  CHECK_THAT(slurp(dir / "stderr.txt"), Catch::Contains("truth.csv: no rows"));
  // A prediction of nan made every metric nan, written as such with exit status 0.
  CHECK(run("nan 1.0\n", "heading_num,range_num\n0,0\n") == 1);
  CHECK_THAT(slurp(dir / "stderr.txt"), Catch::Contains("result.txt, line 1") && Catch::Contains("finite"));
  CHECK_THAT(slurp(dir / "stdout.txt"), !Catch::Contains("nan"));
  CHECK_FALSE(fs::exists(dir / "m.json"));
  // Overflowing finite values: the metrics are inf, which the report refuses too.
  CHECK(run("1e308 1e308\n", "heading_num,range_num\n-1e308,-1e308\n") == 1);
  CHECK_THAT(slurp(dir / "stderr.txt"), Catch::Contains("not finite"));
  CHECK_FALSE(fs::exists(dir / "m.json"));
  fs::remove_all(dir);
}

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "rasr/fit/table_io.hpp"

using namespace rasr::fit;
namespace fs = std::filesystem;

namespace {
fs::path temp(const std::string& name) { return fs::temp_directory_path() / ("rasr_test_fit_table_io_" + name); }
void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }
}  // namespace

TEST_CASE("synthetic CSV round-trips through the calibration reader") {
  SyntheticConfig config;
  config.rows = 500;
  config.scenes = 5;
  const SyntheticGenerator gen(config);
  const fs::path p = temp("synth.csv");
  write_synthetic_csv(p, gen);
  const LabelledTable t = read_labelled_table(p);
  REQUIRE(t.rows() == 500);
  REQUIRE(t.scene_names.size() == 5);
  REQUIRE(t.scene_names[0] == "synthetic_scene_0");
  for (std::size_t i = 0; i < t.rows(); i += 37) {
    const SyntheticRow r = gen.row(i);
    REQUIRE(t.range[i] == r.range);
    REQUIRE(t.heading[i] == r.heading);
    for (std::size_t m = 0; m < 4; ++m) REQUIRE(t.candidate(i, m) == Approx(r.candidates[m]).margin(5e-7));
    REQUIRE(t.heading_pred[i] == Approx(r.heading_pred).margin(5e-7));
    REQUIRE(t.distance_geo[i] == Approx(r.distance_geo).margin(5e-7));
  }
  // The geometric distance: metric but biased short and noisy, with the label's sign mostly.
  double ratio = 0;
  std::size_t same_sign = 0, far = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) {
    if (std::abs(t.range[i]) < 20) continue;
    ++far;
    ratio += t.distance_geo[i] / t.range[i];
    same_sign += (t.distance_geo[i] > 0) == (t.range[i] > 0) ? 1 : 0;
  }
  REQUIRE(far > 100);
  CHECK(ratio / static_cast<double>(far) == Approx(0.5).margin(0.15));
  CHECK(same_sign == far);
  CHECK_FALSE(t.self_pair.size());  // no image ids: no self-pair column
  CHECK(t.invalid_excluded == 0);
  // Subset written and read back keeps the values.
  const fs::path q = temp("subset.csv");
  write_labelled_table(q, t.subset({3, 1}));
  const LabelledTable s = read_labelled_table(q);
  REQUIRE(s.rows() == 2);
  REQUIRE(s.range[0] == t.range[3]);
  REQUIRE(s.candidate(1, 2) == t.candidate(1, 2));
  REQUIRE(s.distance_geo[0] == Approx(t.distance_geo[3]).margin(5e-7));
  fs::remove(p);
  fs::remove(q);
}

TEST_CASE("labelled tables: invalid rows are left out and counted; image ids mark self-pairs") {
  const fs::path p = temp("valid.csv");
  write(p,
        "scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred,"
        "is_valid,image_a,image_b\n"
        "s,1,4,1,1,1,1,4,True,s/a.jpeg,s/b.jpeg\n"
        "s,2,8,2,2,2,2,8,False,s/a.jpeg,s/c.jpeg\n"
        "s,0,0,0,0,0,0,0, yes ,s/a.jpeg,s\\a.jpeg\n");
  const LabelledTable t = read_labelled_table(p);
  REQUIRE(t.rows() == 2);
  CHECK(t.invalid_excluded == 1);
  CHECK(t.range == std::vector<double>{1, 0});
  REQUIRE(t.self_pair.size() == 2);
  CHECK_FALSE(t.is_self_pair(0));
  CHECK(t.is_self_pair(1));  // the same image (backslashes count as '/')
  CHECK(t.subset({1}).is_self_pair(0));
  CHECK_FALSE(t.has_geo());
  fs::remove(p);
}

TEST_CASE("feature CSV has the documented layout") {
  SyntheticConfig config;
  config.rows = 20;
  config.scenes = 2;
  config.feature_count = 5;
  const fs::path p = temp("features.csv");
  write_feature_csv(p, SyntheticGenerator(config));
  std::ifstream in(p);
  std::string header, row;
  std::getline(in, header);
  REQUIRE(header == "pair_id,scene_id,range_num,heading_num,is_valid,syn_feature_000,syn_feature_001,syn_feature_002,"
                    "syn_feature_003,syn_feature_004");
  std::getline(in, row);
  REQUIRE(std::count(row.begin(), row.end(), ',') == 9);
  fs::remove(p);
  config.feature_count = 0;
  REQUIRE_THROWS_AS(write_feature_csv(p, SyntheticGenerator(config)), rasr::InvalidArgument);
}

TEST_CASE("bad calibration CSVs name the file, row and column") {
  const fs::path p = temp("bad.csv");
  write(p, "scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,heading_pred\ns,1,2,3,4,5,6\n");
  REQUIRE_THROWS_WITH(read_labelled_table(p), Catch::Contains("distance_head_d") && Catch::Contains(p.string()));
  write(p,
        "scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred\n"
        "s,1,2,3,4,5,6,7\n"
        "s,1,2,x3,4,5,6,7\n");
  REQUIRE_THROWS_WITH(read_labelled_table(p), Catch::Contains("row 2") && Catch::Contains(p.string()));
  write(p,
        "scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred\n"
        "s,nan,2,3,4,5,6,7\n");
  REQUIRE_THROWS_WITH(read_labelled_table(p), Catch::Contains("finite"));
  write(p, "scene_id,range_num,heading_num,distance_head_a,distance_head_b,distance_head_c,distance_head_d,heading_pred\n");
  REQUIRE_THROWS_WITH(read_labelled_table(p), Catch::Contains("no data rows"));
  fs::remove(p);
}

TEST_CASE("a split job's folder reads as one labelled table, joined on manifest_index") {
  const fs::path dir = temp("job");
  fs::remove_all(dir);
  fs::create_directories(dir / "heads");
  // Four pairs: a valid one, a failed one (left out), a self-pair, one more valid row.
  write(dir / "features.csv",
        "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num,is_valid,failure_reason,"
        "pair_wall_seconds,f0\n"
        "0,s1,p0,s1/p0.json,s1/a.png,s1/b.png,-40.0,5.0,True,,0.1,1\n"
        "1,s1,p1,s1/p1.json,s1/a.png,s1/x.png,nan,nan,False,record:InputError:missing,0.0,\n"
        "2,s2,p2,s2/p2.json,s2/c.png,s2/c.png,0.0,0.0,True,,0.1,2\n"
        "3,s2,p3,s2/p3.json,s2/c.png,s2/d.png,40.0,-5.0,True,,0.1,3\n");
  write(dir / "heading_predictions.csv",
        "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_pred,distance_geo\n"
        "0,s1,p0,s1/p0.json,s1/a.png,s1/b.png,321.5,4.25\n"
        "1,s1,p1,s1/p1.json,s1/a.png,s1/x.png,nan,nan\n"
        "2,s2,p2,s2/p2.json,s2/c.png,s2/c.png,0.5,0.01\n"
        "3,s2,p3,s2/p3.json,s2/c.png,s2/d.png,38.0,-6.5\n");
  const char* heads[] = {"a", "b", "c", "d"};
  for (int h = 0; h < 4; ++h) {
    std::string text = "manifest_index,scene_id,range_pred\n";
    for (int i = 0; i < 4; ++i) text += std::to_string(i) + ",s," + std::to_string(10 * h + i) + ".5\n";
    write(dir / "heads" / ("distance_head_" + std::string(heads[h]) + ".csv"), text);
  }
  const LabelledTable t = read_labelled_table(dir);
  REQUIRE(t.rows() == 3);
  CHECK(t.invalid_excluded == 1);
  CHECK(t.scene_names == std::vector<std::string>{"s1", "s2"});
  CHECK(t.range == std::vector<double>{5.0, 0.0, -5.0});
  CHECK(t.heading_pred == std::vector<double>{321.5, 0.5, 38.0});
  CHECK(t.distance_geo == std::vector<double>{4.25, 0.01, -6.5});
  CHECK(t.self_pair == std::vector<char>{0, 1, 0});
  CHECK(t.candidate(0, 0) == 0.5);
  CHECK(t.candidate(2, 3) == 33.5);
  CHECK(t.candidate(1, 1) == 12.5);

  // Files that disagree are named.
  write(dir / "heads" / "distance_head_c.csv", "manifest_index,range_pred\n0,1\n1,1\n3,1\n2,1\n");
  CHECK_THROWS_WITH(read_labelled_table(dir), Catch::Contains("distance_head_c.csv") && Catch::Contains("manifest_index 3"));
  write(dir / "heads" / "distance_head_c.csv", "manifest_index,range_pred\n0,1\n1,1\n2,1\n");
  CHECK_THROWS_WITH(read_labelled_table(dir), Catch::Contains("distance_head_c.csv ends before"));
  fs::remove(dir / "heads" / "distance_head_c.csv");
  CHECK_THROWS_WITH(read_labelled_table(dir), Catch::Contains("distance_head_c.csv"));
  fs::remove_all(dir);
}

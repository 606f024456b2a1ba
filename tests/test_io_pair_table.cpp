// rasr/io/pair_table.hpp: the one pair-table schema. Its roles partition the columns the way the
// release's configs/heads.yaml does, every per-pair file takes its columns from it, one is_valid
// rule, and training never sees a status column.
#include <catch2/catch.hpp>

#include <limits>
#include <string>
#include <vector>

#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/heading_predictions.hpp"
#include "rasr/io/manifest.hpp"
#include "rasr/io/pair_table.hpp"

using namespace rasr::io;
using Strings = std::vector<std::string>;

TEST_CASE("pair table: columns, order and roles", "[pair_table]") {
  CHECK(pair_metadata_columns() == Strings{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a", "image_b"});
  CHECK(pair_label_columns() == Strings{"heading_num", "range_num"});
  CHECK(pair_status_columns() == Strings{"is_valid", "failure_reason", "pair_wall_seconds"});
  CHECK(pair_leading_columns() == Strings{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a", "image_b",
                                          "heading_num", "range_num", "is_valid", "failure_reason",
                                          "pair_wall_seconds"});
  // The release's configs/heads.yaml metadata_columns (feature_dim 422), in its order.
  CHECK(non_feature_columns() == Strings{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a", "image_b",
                                         "heading_num", "range_num", "range_true", "heading_true", "is_valid",
                                         "failure_reason", "pair_wall_seconds"});
  // Every per-pair file takes them from here.
  CHECK(head_metadata_columns() == pair_metadata_columns());
  CHECK(heading_metadata_columns() == pair_metadata_columns());
  const auto& m = manifest_columns();
  CHECK(Strings(m.begin(), m.end()) == Strings{"manifest_index", "scene_id", "pair_id", "json_rel_path", "image_a",
                                               "image_b", "heading_num", "range_num"});
  CHECK(feature_table_header({"f1", "f,2"}) ==
        "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num,is_valid,failure_reason,"
        "pair_wall_seconds,f1,\"f,2\"\r\n");
}

TEST_CASE("pair table: one line writer", "[pair_table]") {
  PairRow r;
  r.manifest_index = 7;
  r.scene_id = "s1";
  r.pair_id = "p,7";
  r.json_rel_path = "s1/p7.json";
  r.image_a = "s1/a.jpeg";
  r.image_b = "s1/b.jpeg";
  r.heading_num = 8;
  r.range_num = -1;
  r.is_valid = true;
  r.pair_wall_seconds = 0.25;
  r.features = {0.1, 1e-05};
  CHECK(feature_table_line(r, 2) == "7,s1,\"p,7\",s1/p7.json,s1/a.jpeg,s1/b.jpeg,8.0,-1.0,True,,0.25,0.1,1e-05\r\n");
  r.is_valid = false;
  r.failure_reason = "image:InputError:gone";
  r.features.clear();
  r.heading_num = r.range_num = std::numeric_limits<double>::quiet_NaN();  // the test split: no labels
  CHECK(feature_table_line(r, 2) == "7,s1,\"p,7\",s1/p7.json,s1/a.jpeg,s1/b.jpeg,nan,nan,False,image:InputError:gone,0.25,,\r\n");
}

TEST_CASE("pair table: one is_valid rule (str.strip().lower() in 1/true/yes)", "[pair_table]") {
  for (const char* yes : {"True", "true", "TRUE", "1", "yes", " YES ", "\ttrue\r\n"}) CHECK(is_valid_flag(yes));
  // Head training used to drop blanks anywhere ("t rue" was true); now everything reads it alike.
  for (const char* no : {"False", "0", "", "y", "t rue", "true1", "on", "nan"}) CHECK_FALSE(is_valid_flag(no));
}

TEST_CASE("pair table: training reads the descriptor's 422 columns, never a status column", "[pair_table]") {
  const auto& d = rasr::descriptor::feature_names();
  const Strings descriptor(d.begin(), d.end());
  Strings header = pair_leading_columns();
  header.insert(header.end(), descriptor.rbegin(), descriptor.rend());  // any file order
  header.push_back("gpu_seconds");                                     // an extra timing
  CHECK(training_feature_columns(header, "t.csv") == descriptor);
  CHECK(training_feature_columns(header, "t.csv").size() == 422);
  header.erase(header.begin() + 20);
  CHECK_THROWS_WITH(training_feature_columns(header, "t.csv"),
                    Catch::Contains("t.csv") && Catch::Contains("1 of the 422 descriptor columns"));
  // A table of other features (rasr-synth's): every column that is not metadata, label or status.
  CHECK(training_feature_columns({"pair_id", "scene_id", "range_num", "heading_num", "is_valid", "pair_wall_seconds",
                                  "syn_feature_000", "syn_feature_001"},
                                 "s.csv") == Strings{"syn_feature_000", "syn_feature_001"});
  CHECK_THROWS_AS(training_feature_columns({"pair_id", "is_valid"}, "s.csv"), rasr::InputError);
}

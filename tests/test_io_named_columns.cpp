#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/named_columns.hpp"

namespace fs = std::filesystem;
using rasr::io::CsvReader;
using rasr::io::FeatureColumns;
using rasr::io::FeatureColumnsOptions;
using rasr::io::NonFinite;

namespace {

const rasr_test::ScratchFolder& scratch() {
  static const rasr_test::ScratchFolder dir("io_named_columns");
  return dir;
}

fs::path table(const std::string& name, const std::string& text) {
  const fs::path p = scratch().path / name;
  rasr_test::write(p, text);
  return p;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const rasr::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("FeatureColumns names up to five missing columns and the file") {
  const fs::path p = table("missing.csv", "a,b\n1,2\n");
  CsvReader csv(p);
  FeatureColumnsOptions o;
  o.names = std::vector<std::string>{"a", "m1", "m2", "m3", "m4", "m5", "m6", "b"};
  o.names_owner = "the model";
  CHECK(error_of([&] { FeatureColumns(csv, o); }) ==
        p.string() + ": 6 feature columns of the model are missing: m1, m2, m3, m4, m5, ...");
  o.names = std::vector<std::string>{"b", "x"};
  o.names_owner = "the given names";
  CHECK(error_of([&] { FeatureColumns(csv, o); }) == p.string() + ": 1 feature columns of the given names are missing: x");
}

TEST_CASE("FeatureColumns without names takes every column not excluded nor the target, in file order") {
  const fs::path p = table("all.csv", "image_a,f2,heading_num,f1,scene_id\nx.jpeg,2,30,1,s7\n");
  CsvReader csv(p);
  FeatureColumnsOptions o;
  o.excluded = {"image_a", "scene_id"};
  o.target = "heading_num";
  o.metadata = {"scene_id", "pair_id", "image_a"};  // order of the options, not of the file; absent ones left out
  const FeatureColumns cols(csv, o);
  CHECK(cols.names() == std::vector<std::string>{"f2", "f1"});
  CHECK(cols.metadata_names() == std::vector<std::string>{"scene_id", "image_a"});
  REQUIRE(csv.next());
  std::vector<double> v;
  double target = 0;
  REQUIRE(cols.parse(v, target));
  CHECK(v == std::vector<double>{2, 1});
  CHECK(target == 30);
  CHECK(cols.metadata() == std::vector<std::string>{"s7", "x.jpeg"});

  o.excluded = {"image_a", "f2", "f1", "scene_id"};
  CHECK(error_of([&] { FeatureColumns(csv, o); }) == p.string() + ": no feature columns left after the metadata columns");
  o.excluded = {};
  o.target = "range_num";
  CHECK(error_of([&] { FeatureColumns(csv, o); }) ==
        p.string() + ": missing column 'range_num' (header has 5 columns)");
}

TEST_CASE("FeatureColumns' non-finite rules: skip, mean, fail; a non-finite target always skips") {
  const fs::path p = table("nonfinite.csv", "y,f0,f1\n1,nan,2\n2,3,junk\n3,,4\n4,5,6\ninf,7,8\n");
  const std::vector<double> means{-1, -2};
  auto rows = [&](NonFinite rule, const std::vector<double>* m) {
    CsvReader csv(p);
    FeatureColumnsOptions o;
    o.names = std::vector<std::string>{"f0", "f1"};
    o.target = "y";
    o.non_finite = rule;
    o.means = m;
    o.fail_hint = "use --non-finite skip or mean";
    const FeatureColumns cols(csv, o);
    std::vector<std::vector<double>> kept;
    std::vector<double> v;
    double target = 0;
    while (csv.next()) {
      if (cols.parse(v, target)) kept.push_back({target, v[0], v[1]});
    }
    return kept;
  };
  using Rows = std::vector<std::vector<double>>;
  CHECK(rows(NonFinite::skip, &means) == Rows{{4, 5, 6}});
  CHECK(rows(NonFinite::mean, &means) == Rows{{1, -1, 2}, {2, 3, -2}, {3, -1, 4}, {4, 5, 6}});
  CHECK(rows(NonFinite::mean, nullptr) == Rows{{4, 5, 6}});  // no means: as skip
  CHECK(error_of([&] { rows(NonFinite::fail, nullptr); }) ==
        p.string() + ", row 1 (line 2), column 'f0': feature 'f0' is not a finite number (\"nan\"); use --non-finite "
                     "skip or mean");
}

TEST_CASE("FeatureColumns' zero rule keeps every row; float parsing treats a value beyond float's range as non-finite") {
  const fs::path p = table("zero.csv", "f0,f1,f2\n1e39,2,-1e39\nnan,,junk\n0.1,3e38,-inf\n");
  CsvReader csv(p);
  FeatureColumnsOptions o;
  o.non_finite = NonFinite::zero;
  const FeatureColumns cols(csv, o);
  std::vector<std::vector<float>> floats;
  std::vector<std::vector<double>> doubles;
  std::vector<double> v;
  double target = -1;
  while (csv.next()) {
    float f[3] = {-1, -1, -1};
    CHECK(cols.parse(f));
    floats.push_back({f[0], f[1], f[2]});
    CHECK(cols.parse(v, target));
    CHECK(target == 0);  // no target column
    doubles.push_back(v);
  }
  using F = std::vector<std::vector<float>>;
  // 1e39 is a finite double, but float32 holds at most about 3.4e38: as a float feature it is 0.
  CHECK(floats == F{{0, 2, 0}, {0, 0, 0}, {static_cast<float>(0.1), 3e38f, 0}});
  using D = std::vector<std::vector<double>>;
  CHECK(doubles == D{{1e39, 2, -1e39}, {0, 0, 0}, {0.1, 3e38, 0}});

  // The other rules over floats: skip drops the row, fail names the cell.
  CsvReader again(p);
  o.non_finite = NonFinite::fail;
  const FeatureColumns failing(again, o);
  REQUIRE(again.next());
  float f[3];
  CHECK(error_of([&] { failing.parse(f); }) ==
        p.string() + ", row 1 (line 2), column 'f0': feature 'f0' is not a finite number (\"1e39\")");
  CsvReader third(p);
  o.non_finite = NonFinite::skip;
  const FeatureColumns skipping(third, o);
  REQUIRE(third.next());
  CHECK_FALSE(skipping.parse(f));
}

TEST_CASE("feature_cell and float_feature_cell: the one cell rule") {
  using rasr::io::feature_cell;
  using rasr::io::float_feature_cell;
  double d = 0;
  float f = 0;
  CHECK((feature_cell(" +2.5 ", d) && d == 2.5));
  CHECK_FALSE(feature_cell("", d));
  CHECK_FALSE(feature_cell("nan", d));
  CHECK_FALSE(feature_cell("-Infinity", d));
  CHECK_FALSE(feature_cell("1e400", d));  // inf as a double
  CHECK_FALSE(feature_cell("1,5", d));
  CHECK((feature_cell("1e39", d) && d == 1e39));
  CHECK_FALSE(float_feature_cell("1e39", f));
  CHECK_FALSE(float_feature_cell("-1e39", f));
  CHECK((float_feature_cell("0.1", f) && f == static_cast<float>(0.1)));  // rounded once, from the double
  CHECK((float_feature_cell("3.4e38", f) && f == 3.4e38f));
}

TEST_CASE("Column: text, finite numbers, errors naming file, row and column") {
  const fs::path p = table("column.csv", "a,b\nx,1.5\ny,nan\nz,oops\n");
  CsvReader csv(p);
  const rasr::io::Column b = rasr::io::require_column(csv, "b");
  CHECK_FALSE(rasr::io::optional_column(csv, "c"));
  CHECK(rasr::io::optional_column(csv, "a")->index() == 0);
  CHECK(error_of([&] { rasr::io::require_column(csv, "c"); }) == p.string() + ": missing column 'c' (header has 2 columns)");
  REQUIRE(csv.next());
  CHECK(b.finite() == 1.5);
  REQUIRE(csv.next());
  CHECK(std::isnan(b.number()));
  CHECK(error_of([&] { b.finite(); }) == p.string() + ", row 2 (line 3), column 'b': value must be finite");
  REQUIRE(csv.next());
  CHECK(error_of([&] { b.number(); }) == p.string() + ", row 3 (line 4), column 'b': 'oops' is not a number");

  const auto present = rasr::io::present_columns(csv, {"b", "none", "a"});
  CHECK(present.names == std::vector<std::string>{"b", "a"});
  CHECK(present.cells() == std::vector<std::string>{"oops", "z"});
}

TEST_CASE("JoinedReaders advances files together and checks their key column") {
  const fs::path a = table("join_a.csv", "manifest_index,x\n0,a\n1,b\n");
  const fs::path b = table("join_b.csv", "y,manifest_index\nA,0\nB,1\n");
  const fs::path shorter = table("join_short.csv", "manifest_index\n0\n");
  const fs::path other = table("join_other.csv", "manifest_index\n0\n2\n");
  {
    CsvReader ra(a), rb(b);
    rasr::io::JoinedReaders rows({&ra, &rb}, "manifest_index");
    const rasr::io::Column x = rasr::io::require_column(ra, "x"), y = rasr::io::require_column(rb, "y");
    std::string seen;
    while (rows.next()) seen += std::string(x.text()) + std::string(y.text());
    CHECK(seen == "aAbB");
    CHECK(&rows.lead() == &ra);
  }
  {
    CsvReader ra(a), rs(shorter);
    rasr::io::JoinedReaders rows({&ra, &rs}, "manifest_index");
    REQUIRE(rows.next());
    CHECK(error_of([&] { rows.next(); }) == shorter.string() + " ends before " + a.string() +
                                                ", row 2 (line 3): the files of a job folder must list the same pairs");
  }
  {
    CsvReader ra(a), ro(other);
    rasr::io::JoinedReaders rows({&ra, &ro}, "manifest_index");
    REQUIRE(rows.next());
    CHECK(error_of([&] { rows.next(); }) ==
          other.string() + ", row 2 (line 3), column 'manifest_index': manifest_index 2 where " + a.string() +
              " has 1: the files of a job folder must list the same pairs in the same order");
  }
  {
    CsvReader ra(a), rx(table("join_nokey.csv", "z\n0\n"));
    CHECK(error_of([&] { rasr::io::JoinedReaders({&ra, &rx}, "manifest_index"); }) ==
          (scratch().path / "join_nokey.csv").string() + ": missing column 'manifest_index' (header has 1 columns)");
  }
}

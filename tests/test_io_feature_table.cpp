#include <catch2/catch.hpp>

#include "file_helpers.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/feature_table.hpp"

namespace fs = std::filesystem;

namespace {

fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("rasr_test_feature_table_" + name);
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

// A table past one 4 MiB read whose rows vary in length: numbers in several spellings, empty and
// junk cells, quoted cells (feature and metadata), invalid rows and CRLF line ends.
std::string messy_table(std::size_t rows, std::size_t features) {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> pick(0, 19);
  std::normal_distribution<double> value(0.0, 3.0);
  std::string text = "scene_id,is_valid,image_a";
  for (std::size_t j = 0; j < features; ++j) text += ",f" + std::to_string(j);
  text += "\r\n";
  for (std::size_t r = 0; r < rows; ++r) {
    text += std::to_string(r % 13) + (r % 17 == 5 ? ",False," : ",True,");
    text += r % 29 == 0 ? rasr::io::csv_field("a,\"" + std::to_string(r) + "\".jpeg") : "a" + std::to_string(r) + ".jpeg";
    for (std::size_t j = 0; j < features; ++j) {
      text += ',';
      switch (pick(rng)) {
        case 0: break;                               // empty: 0
        case 1: text += "nan"; break;                // not finite: 0
        case 2: text += "junk"; break;               // unparsable: 0
        case 3: text += "\"" + std::to_string(value(rng)) + "\""; break;  // quoted number
        case 4: text += " +" + std::to_string(std::abs(value(rng))) + " "; break;
        case 5: text += "1e39"; break;               // finite double, float overflow: 0
        default: {
          char buf[32];
          std::snprintf(buf, sizeof buf, "%.17g", value(rng));
          text += buf;
        }
      }
    }
    text += r % 4 == 0 ? "\r\n" : "\n";
  }
  return text;
}

// The same table the slow way: CsvReader field by field and feature_value per cell.
rasr::io::FeatureBlock reference(const fs::path& file, const std::vector<std::string>& names) {
  rasr::io::CsvReader csv(file);
  std::vector<std::size_t> columns;
  for (const auto& n : names) columns.push_back(csv.require_column(n));
  const std::size_t valid_col = csv.require_column("is_valid"), scene = csv.require_column("scene_id"),
                    image = csv.require_column("image_a");
  std::vector<std::vector<float>> rows;
  rasr::io::FeatureBlock out;
  while (csv.next()) {
    const bool valid = rasr::io::is_valid_flag(csv.field(valid_col));
    rows.emplace_back();
    for (const auto c : columns) rows.back().push_back(valid ? rasr::io::feature_value(csv.field(c)) : 0.0f);
    out.metadata.emplace_back(csv.field(scene));
    out.metadata.emplace_back(csv.field(image));
  }
  out.metadata_width = 2;
  out.values.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(names.size()));
  for (std::size_t r = 0; r < rows.size(); ++r)
    for (std::size_t j = 0; j < names.size(); ++j)
      out.values(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(j)) = rows[r][j];
  return out;
}

}  // namespace

TEST_CASE("Feature blocks hold the same values and metadata as reading cell by cell", "[features]") {
  const std::size_t features = 40;
  const auto p = write_temp("messy.csv", messy_table(12000, features));
  REQUIRE(fs::file_size(p) > (std::size_t{4} << 20));
  // Some features in another order than the file's, so cells are picked, not copied in a run.
  std::vector<std::string> names;
  for (std::size_t j = 0; j < features; j += 3) names.push_back("f" + std::to_string(features - 1 - j));
  for (std::size_t j = 1; j < features; j += 3) names.push_back("f" + std::to_string(j));
  const auto expected = reference(p, names);
  REQUIRE(expected.rows() == 12000);

  for (const std::size_t block_rows : {std::size_t{1}, std::size_t{7}, std::size_t{4096}}) {
    INFO("block rows " << block_rows);
    rasr::io::FeatureTableReader reader({p}, names);
    REQUIRE(reader.metadata_columns() == std::vector<std::string>{"scene_id", "image_a"});
    rasr::io::FeatureBlock block;
    Eigen::Index row = 0;
    std::size_t value_mismatches = 0, meta_mismatches = 0;
    while (reader.read(block_rows, block)) {
      CHECK(block.first_row == static_cast<std::uint64_t>(row));
      for (Eigen::Index r = 0; r < block.rows(); ++r, ++row) {
        for (Eigen::Index j = 0; j < block.values.cols(); ++j) {
          // Bit equality, NaN excluded by the reader's contract (values are finite).
          value_mismatches += block.values(r, j) != expected.values(row, j);
        }
        for (std::size_t m = 0; m < 2; ++m) meta_mismatches += block.meta(r, m) != expected.meta(row, m);
      }
    }
    CHECK(row == expected.rows());
    CHECK(value_mismatches == 0);
    CHECK(meta_mismatches == 0);
    CHECK(reader.bytes_read() == reader.total_bytes());
  }
  fs::remove(p);
}

TEST_CASE("Raw blocks convert the same in any split of their rows", "[features]") {
  const auto p = write_temp("split.csv", messy_table(500, 12));
  const std::vector<std::string> names = {"f3", "f0", "f11", "f7"};
  const auto whole = rasr::io::read_feature_table(p, names);
  rasr::io::FeatureTableReader reader({p, p}, names);  // the file twice reads as one table
  rasr::io::RawFeatureBlock raw;
  rasr::io::FeatureBlock block;
  Eigen::Index row = 0;
  std::size_t mismatches = 0;
  while (reader.read_raw(333, raw)) {
    raw.prepare(block);
    const std::size_t n = raw.rows();
    raw.convert(n / 2, n, block);  // the second half first, as another thread might
    raw.convert(0, n / 2, block);
    for (Eigen::Index r = 0; r < block.rows(); ++r, ++row)
      for (Eigen::Index j = 0; j < 4; ++j) mismatches += block.values(r, j) != whole.values(row % whole.rows(), j);
  }
  CHECK(row == 2 * whole.rows());
  CHECK(mismatches == 0);
  fs::remove(p);
}

namespace {

// Named after the test file, as before: rasr_test_feature_table_<name>_<pid>.
struct TempDir : rasr_test::ScratchFolder {
  explicit TempDir(const std::string& name) : ScratchFolder("feature_table_" + name) {}
};

}  // namespace

TEST_CASE("feature table: blocks, torn lines, resume and commit", "[feature_table]") {
  using namespace rasr::io;
  using rasr_test::read;
  TempDir t("table");
  const fs::path out = t.path / "features.csv";
  const std::vector<std::string> names = {"f0", "f1"};
  FeatureRow ok;
  ok.manifest_index = 0;
  ok.scene_id = "9";
  ok.pair_id = "0002";
  ok.json_rel_path = "9/0002.json";
  ok.image_a = "a.jpeg";
  ok.image_b = "b,c.jpeg";
  ok.heading_num = 8;
  ok.range_num = -0.5;
  ok.is_valid = true;
  ok.pair_wall_seconds = 0.25;
  ok.features = {0.1, std::numeric_limits<double>::quiet_NaN()};
  FeatureRow failed;
  failed.manifest_index = 1;
  failed.scene_id = "9";
  failed.failure_reason = "record:InputError:could not resolve image x";
  {
    FeatureTableWriter w(out, names, false);
    w.add(ok);
    w.flush();
    w.add(failed);
    // Destroyed without commit (a crash after the block): the flushed rows stay in .partial.
  }
  CHECK_FALSE(fs::exists(out));
  const std::string partial = read(t.path / "features.csv.partial");
  const std::string header =
      "manifest_index,scene_id,pair_id,json_rel_path,image_a,image_b,heading_num,range_num,"
      "is_valid,failure_reason,pair_wall_seconds,f0,f1\r\n";
  const std::string line0 = "0,9,0002,9/0002.json,a.jpeg,\"b,c.jpeg\",8.0,-0.5,True,,0.25,0.1,nan\r\n";
  const std::string line1 = "1,9,,,,,nan,nan,False,record:InputError:could not resolve image x,0.0,,\r\n";
  CHECK(partial == header + line0 + line1);

  // A torn last line (killed mid-write) is dropped on resume.
  std::ofstream(t.path / "features.csv.partial", std::ios::app) << "2,9,0003,9/00";
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing() == std::vector<std::size_t>{0, 1});
    CHECK(w.has(1));
    CHECK_FALSE(w.has(2));
    FeatureRow next = ok;
    next.manifest_index = 2;
    w.add(next);
    w.commit();
  }
  CHECK_FALSE(fs::exists(t.path / "features.csv.partial"));
  const std::string line2 = "2" + line0.substr(1);
  CHECK(read(out) == header + line0 + line1 + line2);

  // Resuming a finished table continues it; another header is refused, naming the file.
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing().size() == 3);
    w.commit();
  }
  CHECK(read(out) == header + line0 + line1 + line2);
  CHECK_THROWS_WITH(FeatureTableWriter(out, {"other"}, true),
                    Catch::Contains("features.csv") && Catch::Contains("header"));
  // Without --resume a new table replaces the old one only at commit.
  {
    FeatureTableWriter w(out, names, false);
    CHECK(w.existing().empty());
    CHECK(read(out).size() > header.size());
    w.commit();
  }
  CHECK(read(out) == header);

  // A .partial damaged in the middle (a block of zeros where a row was, or a row cut short) is
  // refused, named, and left unchanged: extending it would hide the hole.
  for (const std::string& damage : {std::string(12, '\0') + "\r\n", std::string("1,9,,,,\r\n"),
                                    std::string("x") + line1}) {
    INFO(damage);
    const std::string damaged = header + line0 + damage + line1 + "2,9,00";
    std::ofstream(t.path / "features.csv.partial", std::ios::binary | std::ios::trunc) << damaged;
    CHECK_THROWS_AS(FeatureTableWriter(out, names, true), rasr::InputError);
    CHECK_THROWS_WITH(FeatureTableWriter(out, names, true),
                      Catch::Contains("features.csv.partial") && Catch::Contains("damaged before its last line") &&
                          Catch::Contains("row 2 (line 3)"));
    CHECK(read(t.path / "features.csv.partial") == damaged);
  }
  // Killed while the header was being written: the table starts over.
  std::ofstream(t.path / "features.csv.partial", std::ios::binary | std::ios::trunc) << header.substr(0, 20);
  {
    FeatureTableWriter w(out, names, true);
    CHECK(w.existing().empty());
    w.commit();
  }
  CHECK(read(out) == header);
}

TEST_CASE("Training tables read their cells as the inference reader does: 1e39, nan, empty and junk are 0",
          "[feature_table]") {
  using namespace rasr::io;
  TempDir t("training");
  const fs::path p = t.path / "train.csv";
  rasr_test::write(p,
                   "scene_id,range_num,heading_num,is_valid,f0,f1,f2\n"
                   "s1,-2.5,20,True,1e39,nan,1.5\n"
                   "s2,3,-40,False,,junk,-1e39\n"
                   "s1,0.5,8,true,\" 2.25\",inf,3e38\n");
  const std::vector<std::string> names{"f2", "f0", "f1"};
  const TrainingTable table = read_training_table(p, names, false);
  REQUIRE(table.rows() == 3);
  CHECK(table.names == names);
  CHECK(table.x == std::vector<float>{1.5f, 0, 0, 0, 0, 0, 3e38f, 2.25f, 0});
  CHECK(table.range == std::vector<float>{-2.5f, 3, 0.5f});
  CHECK(table.heading == std::vector<float>{20, -40, 8});
  CHECK(table.valid == std::vector<char>{1, 0, 1});
  CHECK(table.scene == std::vector<std::uint32_t>{0, 1, 0});
  // The valid rows hold exactly what the heads' reader gives a trained head at inference.
  const FeatureBlock inference = read_feature_table(p, names);
  for (Eigen::Index r : {0, 2})
    for (Eigen::Index j = 0; j < 3; ++j)
      CHECK(inference.values(r, j) == table.x[static_cast<std::size_t>(r * 3 + j)]);

  // Without names: every column but the pair table's metadata, labels and status, in file order.
  CHECK(read_training_table(p, std::nullopt, false).names == std::vector<std::string>{"f0", "f1", "f2"});

  auto error_of = [](const fs::path& file, const std::optional<std::vector<std::string>>& n) -> std::string {
    try {
      read_training_table(file, n, false);
    } catch (const rasr::InputError& e) {
      return e.what();
    }
    return "";
  };
  CHECK(error_of(p, std::vector<std::string>{"f0", "g", "f1"}) ==
        p.string() + ": 1 feature columns of the given names are missing: g");
  const fs::path nan_label = t.path / "nan_label.csv";
  rasr_test::write(nan_label, "range_num,heading_num,f0\n1,2,3\n4,nan,5\n");
  CHECK(error_of(nan_label, std::nullopt) == nan_label.string() + ", row 2 (line 3), column 'heading_num': value must be finite");
  const fs::path junk_label = t.path / "junk_label.csv";
  rasr_test::write(junk_label, "range_num,heading_num,f0\nfar,2,3\n");
  CHECK_THAT(error_of(junk_label, std::nullopt),
             Catch::StartsWith(junk_label.string() + ", row 1 (line 2), column 'range_num'"));
  const fs::path no_label = t.path / "no_label.csv";
  rasr_test::write(no_label, "range_num,f0\n1,3\n");
  CHECK_THAT(error_of(no_label, std::nullopt), Catch::Contains(no_label.string()) && Catch::Contains("heading_num"));
  const fs::path empty = t.path / "empty.csv";
  rasr_test::write(empty, "range_num,heading_num,f0\n");
  CHECK(error_of(empty, std::nullopt) == empty.string() + ": no data rows");
}

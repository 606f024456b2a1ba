// Golden test of the per-pair command calibration against the released reference's outputs.
#include <catch2/catch.hpp>
#include <zip.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "log_capture.hpp"
#include "rasr/batch/calibrate_files.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/result_txt.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {
const fs::path kData = fs::path(RASR_TEST_DATA) / "calibration";
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

rasr::Calibration release() {
  return rasr::io::load_calibration(kRelease / "lastmeter_config.json", kRelease / "heading_transform.json");
}

rasr::batch::CalibrateFilesOptions options_for(const fs::path& out, const fs::path& data = kData) {
  rasr::batch::CalibrateFilesOptions o;
  for (const char* h : {"a", "b", "c", "d"}) o.head_csvs.push_back(data / (std::string("distance_head_") + h + ".csv"));
  o.heading_csv = data / "heading_predictions.csv";
  o.out_dir = out;
  o.progress = false;
  return o;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string zip_entry(const fs::path& zip_path, std::size_t* entries) {
  int err = 0;
  zip_t* z = zip_open(zip_path.c_str(), ZIP_RDONLY, &err);
  REQUIRE(z != nullptr);
  *entries = static_cast<std::size_t>(zip_get_num_entries(z, 0));
  zip_stat_t st;
  REQUIRE(zip_stat(z, "result.txt", 0, &st) == 0);
  std::string content(st.size, '\0');
  zip_file_t* f = zip_fopen(z, "result.txt", 0);
  REQUIRE(f != nullptr);
  REQUIRE(zip_fread(f, content.data(), st.size) == static_cast<zip_int64_t>(st.size));
  zip_fclose(f);
  zip_close(z);
  return content;
}

// Copies the fixture inputs, letting `edit` change one file's text.
fs::path edited_inputs(const std::string& name, const std::string& file, std::string (*edit)(std::string)) {
  const fs::path dir = fresh_dir(name);
  for (const auto& entry : fs::directory_iterator(kData)) {
    if (entry.is_regular_file()) fs::copy_file(entry.path(), dir / entry.path().filename());
  }
  const std::string text = edit(slurp(dir / file));
  std::ofstream(dir / file, std::ios::binary | std::ios::trunc) << text;
  return dir;
}
}  // namespace

TEST_CASE("golden: the fixture inputs give the reference's outputs byte for byte") {
  const fs::path out = fresh_dir("golden");
  const auto report = rasr::batch::calibrate_files(release(), options_for(out));
  CHECK(report.rows == 20118);
  CHECK(slurp(out / "result.txt") == slurp(kData / "expected" / "result.txt"));
  CHECK(slurp(out / "distance_col.csv") == slurp(kData / "expected" / "distance_col.csv"));
  CHECK(slurp(out / "heading_col.csv") == slurp(kData / "expected" / "heading_col.csv"));
  std::size_t entries = 0;
  CHECK(zip_entry(out / "result.zip", &entries) == slurp(kData / "expected" / "result.txt"));
  CHECK(entries == 1);
  // The reference packager's archive (Python zipfile), byte for byte: the release checks its SHA-256.
  CHECK(slurp(out / "result.zip") == slurp(kData / "expected" / "result.zip"));
  // Nothing but the four outputs is left in the directory (no temporaries).
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(out)) files += e.is_regular_file() ? 1 : 0;
  CHECK(files == 4);
  fs::remove_all(out);
}

TEST_CASE("golden: the per-pair API gives the same commands as the file path") {
  const auto cal = release();
  std::vector<rasr::io::CsvReader> heads;
  for (const char* h : {"a", "b", "c", "d"}) heads.emplace_back(kData / (std::string("distance_head_") + h + ".csv"));
  rasr::io::CsvReader heading(kData / "heading_predictions.csv");
  std::ifstream expected(kData / "expected" / "result.txt");
  const std::size_t value = heads[0].require_column("range_pred");
  const std::size_t ia = heads[0].require_column("image_a"), ib = heads[0].require_column("image_b");
  const std::size_t hv = heading.require_column("heading_pred");
  std::string line;
  std::size_t rows = 0, mismatches = 0;
  while (heading.next()) {
    double c[4];
    for (std::size_t h = 0; h < 4; ++h) {
      REQUIRE(heads[h].next());
      c[h] = heads[h].number(value);
    }
    const rasr::Command cmd =
        cal.command(rasr::Span<double>(c), heading.number(hv), heads[0].field(ia), heads[0].field(ib));
    REQUIRE(std::getline(expected, line));
    const bool self = rasr::is_self_pair(heads[0].field(ia), heads[0].field(ib));
    const std::string got = self ? "0.000000 0.000000" : rasr::io::format_result_line(cmd.heading_deg, cmd.distance_m);
    if (got != line && mismatches++ < 5) FAIL_CHECK("row " << rows << ": " << got << " != " << line);
    ++rows;
  }
  CHECK(rows == 20118);
  CHECK(mismatches == 0);
}

TEST_CASE("the rasr-calibrate binary produces the golden result") {
  const fs::path out = fresh_dir("binary");
  const std::string cmd = std::string(RASR_BIN_DIR) + "/rasr-calibrate --quiet --heads " + (kData / "distance_head_a.csv").string() +
                          " " + (kData / "distance_head_b.csv").string() + " " + (kData / "distance_head_c.csv").string() +
                          " " + (kData / "distance_head_d.csv").string() + " --heading " +
                          (kData / "heading_predictions.csv").string() + " --expected-rows 20118 --out " + out.string() +
                          " > " + (out / "stdout.json").string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  CHECK(slurp(out / "result.txt") == slurp(kData / "expected" / "result.txt"));
  CHECK(slurp(out / "result.zip") == slurp(kData / "expected" / "result.zip"));
  CHECK_THAT(slurp(out / "stdout.json"), Catch::Contains("\"rows\": 20118") && Catch::Contains("result.txt"));
  // A wrong --expected-rows fails and names the counts.
  const std::string bad = std::string(RASR_BIN_DIR) + "/rasr-calibrate --quiet --heads " + (kData / "distance_head_a.csv").string() +
                          " " + (kData / "distance_head_b.csv").string() + " " + (kData / "distance_head_c.csv").string() +
                          " " + (kData / "distance_head_d.csv").string() + " --heading " +
                          (kData / "heading_predictions.csv").string() + " --expected-rows 5 --out " + (out / "x").string() +
                          " 2> " + (out / "stderr.txt").string();
  CHECK(std::system(bad.c_str()) != 0);
  CHECK_THAT(slurp(out / "stderr.txt"), Catch::Contains("has 20118 rows, expected 5"));
  CHECK_FALSE(fs::exists(out / "x" / "result.txt"));
  // The self-pair count check: the fixture has 373 self-pairs.
  auto options = options_for(out / "y");
  options.expected_self_pairs = 373;
  CHECK(rasr::batch::calibrate_files(release(), options).self_pairs == 373);
  options.expected_self_pairs = 51354;
  CHECK_THROWS_WITH(rasr::batch::calibrate_files(release(), options),
                    Catch::Contains("self-pair count mismatch: 373 rows") && Catch::Contains("expected 51354"));
  fs::remove_all(out);
}

TEST_CASE("input errors name the file and row, and leave earlier outputs intact") {
  const fs::path out = fresh_dir("errors_out");
  std::ofstream(out / "result.txt") << "previous\n";

  auto run = [&](const fs::path& data) {
    try {
      rasr::batch::calibrate_files(release(), options_for(out, data));
    } catch (const rasr::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };

  // A head file that ends early.
  auto dir = edited_inputs("short", "distance_head_c.csv", [](std::string t) {
    return t.substr(0, t.rfind('\n', t.size() - 2) + 1);
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_c.csv ends after 20117 data rows, but") &&
                           Catch::Contains("distance_head_a.csv, row 20118 (line 20119) goes on"));

  // A heading file that ends early.
  dir = edited_inputs("short_heading", "heading_predictions.csv", [](std::string t) {
    return t.substr(0, t.rfind('\n', t.size() - 2) + 1);
  });
  CHECK_THAT(run(dir), Catch::Contains("heading_predictions.csv ends after 20117 data rows"));

  // Misaligned pair ids.
  dir = edited_inputs("misaligned", "distance_head_b.csv", [](std::string t) {
    const auto pos = t.find(",p5,");
    return t.replace(pos, 4, ",p6,");
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_b.csv, row 6 (line 7), column 'pair_id': metadata mismatch") &&
                           Catch::Contains("'p6' here but 'p5'"));

  // The heading file names another pair than the head files.
  dir = edited_inputs("misaligned_heading", "heading_predictions.csv", [](std::string t) {
    const auto pos = t.find(",p9,");
    return t.replace(pos, 4, ",p8,");
  });
  CHECK_THAT(run(dir), Catch::Contains("heading_predictions.csv, row 10 (line 11), column 'pair_id': metadata mismatch") &&
                           Catch::Contains("'p8' here but 'p9' in row 10 of the head CSVs"));

  // The heading file goes on after the head files end.
  dir = edited_inputs("long_heading", "heading_predictions.csv", [](std::string t) {
    return t + "20118,scene0,p20118,a.jpeg,b.jpeg,1.0\r\n";
  });
  CHECK_THAT(run(dir), Catch::Contains("heading_predictions.csv, row 20119 (line 20120): an extra row"));

  // Non-finite predictions, in a head file and in the heading file.
  dir = edited_inputs("nan_range", "distance_head_b.csv", [](std::string t) {
    const auto line = t.find("\n7,");
    const auto comma = t.rfind(',', t.find('\n', line + 1));
    return t.replace(comma + 1, t.find('\r', comma) - comma - 1, "nan");
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_b.csv, row 8 (line 9), column 'range_pred': 'nan' is not finite"));
  dir = edited_inputs("inf_heading", "heading_predictions.csv", [](std::string t) {
    const auto line = t.find("\n2,");
    const auto comma = t.rfind(',', t.find('\n', line + 1));
    return t.replace(comma + 1, t.find('\r', comma) - comma - 1, "-inf");
  });
  CHECK_THAT(run(dir),
             Catch::Contains("heading_predictions.csv, row 3 (line 4), column 'heading_pred': '-inf' is not finite"));

  // A row with an extra field, and a header naming range_pred twice.
  dir = edited_inputs("extra_field", "distance_head_a.csv", [](std::string t) {
    const auto line = t.find("\n4,");
    return t.insert(t.find('\r', line + 1), ",9.5");
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_a.csv, row 5 (line 6), column 7: has 7 fields, the header has 6"));
  dir = edited_inputs("dup_header", "distance_head_d.csv", [](std::string t) {
    return t.replace(t.find("pair_id"), 7, "range_pred");
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_d.csv, header (line 1), column 6: duplicate column name 'range_pred'"));

  // An unparsable value.
  dir = edited_inputs("nan_text", "distance_head_d.csv", [](std::string t) {
    const auto line = t.find("\n3,");
    const auto comma = t.rfind(',', t.find('\n', line + 1));
    return t.replace(comma + 1, t.find('\r', comma) - comma - 1, "abc");
  });
  CHECK_THAT(run(dir), Catch::Contains("distance_head_d.csv, row 4") && Catch::Contains("column 'range_pred'") &&
                           Catch::Contains("'abc' is not a number"));

  // A missing column.
  dir = edited_inputs("no_column", "heading_predictions.csv", [](std::string t) {
    return t.replace(t.find("heading_pred"), 12, "heading_deg");
  });
  CHECK_THAT(run(dir), Catch::Contains("heading_predictions.csv: missing column 'heading_pred'"));

  CHECK(slurp(out / "result.txt") == "previous\n");
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(out)) files += e.is_regular_file() ? 1 : 0;
  CHECK(files == 1);
  fs::remove_all(out);
}

TEST_CASE("with the protocol decoder selected, the file path gives the per-pair commands") {
  const fs::path dir = fresh_dir("decoder");
  nlohmann::json config = rasr::io::read_json_file(kRelease / "lastmeter_config.json");
  config["decoder"] = {{"kind", "protocol_manifold"}, {"heading_weight", 1.0}, {"distance_weight", 1.0}};
  std::ofstream(dir / "lastmeter_config.json") << config.dump(2);
  const auto cal = rasr::io::load_calibration(dir / "lastmeter_config.json", kRelease / "heading_transform.json");
  REQUIRE(cal.decoder().enabled());
  const auto report = rasr::batch::calibrate_files(cal, options_for(dir / "out"));
  CHECK(report.rows == 20118);

  std::vector<rasr::io::CsvReader> heads;
  for (const char* h : {"a", "b", "c", "d"}) heads.emplace_back(kData / (std::string("distance_head_") + h + ".csv"));
  rasr::io::CsvReader heading(kData / "heading_predictions.csv");
  rasr::io::CsvReader distance_col(dir / "out" / "distance_col.csv");
  std::ifstream result(dir / "out" / "result.txt");
  const std::size_t value = heads[0].require_column("range_pred");
  const std::size_t ia = heads[0].require_column("image_a"), ib = heads[0].require_column("image_b");
  std::size_t mismatches = 0, off_manifold = 0, rows = 0;
  std::string line;
  while (heading.next()) {
    double c[4];
    for (std::size_t h = 0; h < 4; ++h) {
      REQUIRE(heads[h].next());
      c[h] = heads[h].number(value);
    }
    REQUIRE(distance_col.next());
    REQUIRE(std::getline(result, line));
    const rasr::Command cmd = cal.command(rasr::Span<double>(c), heading.number(heading.require_column("heading_pred")));
    const bool self = rasr::is_self_pair(heads[0].field(ia), heads[0].field(ib));
    const std::string expected = self ? "0.000000 0.000000" : rasr::io::format_result_line(cmd.heading_deg, cmd.distance_m);
    if (line != expected && mismatches++ < 5) FAIL_CHECK("row " << rows << ": " << line << " != " << expected);
    CHECK(distance_col.number(distance_col.require_column("range_pred")) == Approx(cmd.distance_m).margin(1e-9));
    // Decoded commands lie on the label manifold: distance = -k/2, heading = wrap180(4k).
    if (!self) {
      const double k = -2.0 * cmd.distance_m;
      if (std::abs(k - std::round(k)) > 1e-9 || std::abs(rasr::wrap180(4.0 * k) - cmd.heading_deg) > 1e-9) ++off_manifold;
    }
    ++rows;
  }
  CHECK(rows == 20118);
  CHECK(mismatches == 0);
  CHECK(off_manifold == 0);
  fs::remove_all(dir);
}

TEST_CASE("official test split counts: by default for submission-sized inputs, overridden by explicit counts") {
  using rasr::batch::expected_counts;
  rasr::batch::CalibrateFilesOptions o;
  // Below the recognition size nothing is assumed (fixtures, hold-outs, the diagnostic set).
  CHECK_FALSE(expected_counts(o, rasr::batch::kOfficialRecognitionRows - 1).rows);
  CHECK_FALSE(expected_counts(o, 20118).self_pairs);
  // A table of the test split's size, or one that lost shards, is held to the official counts.
  for (std::size_t rows : {rasr::batch::kOfficialTestRows, std::size_t{2'079'837}, rasr::batch::kOfficialRecognitionRows}) {
    const auto c = expected_counts(o, rows);
    CHECK(c.official);
    CHECK(c.rows == std::optional<std::size_t>(2'773'116));
    CHECK(c.self_pairs == std::optional<std::size_t>(51'354));
  }
  o.expected_rows = 1'500'000;  // --expected-rows: another split, its own count and no self-pair default
  CHECK(expected_counts(o, 1'500'000).rows == std::optional<std::size_t>(1'500'000));
  CHECK_FALSE(expected_counts(o, 1'500'000).self_pairs);
  CHECK_FALSE(expected_counts(o, 1'500'000).official);
  o.expected_rows.reset();
  o.official_counts = false;  // --no-expected-counts
  CHECK_FALSE(expected_counts(o, rasr::batch::kOfficialTestRows).rows);
}

TEST_CASE("calibrate_files sends its progress to the options' log sink, nothing to stderr") {
  const fs::path out = fresh_dir("calibrate_log");
  rasr::batch::CalibrateFilesOptions options = options_for(out);
  options.progress = true;
  rasr_test::LogCapture log;
  options.log = log.sink();
  log.run([&] { rasr::batch::calibrate_files(release(), options); });
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "rasr-calibrate: "));
  CHECK(log.defaults.empty());
  CHECK(log.stderr_text.empty());
  fs::remove_all(out);
}

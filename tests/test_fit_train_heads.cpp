// Heads trained by rasr-fit --train-heads load through rasr's checkpoint reader and evaluate
// through rasr-heads exactly as LibTorch evaluated them after training.
#include <catch2/catch.hpp>

#include "log_capture.hpp"

#include <zip.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "rasr/descriptor.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/train_heads.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/head_files.hpp"
#include "rasr/io/pair_table.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;

namespace {

int run(const std::string& command, std::string* output = nullptr) {
  const fs::path log = fs::temp_directory_path() / ("rasr_test_fit_train_heads_" + std::to_string(::getpid()) + ".log");
  const int rc = std::system((command + " > " + log.string() + " 2>&1").c_str());
  if (output) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *output = ss.str();
  }
  return rc;
}

// The last column of every data row of a CSV (CRLF tolerated).
std::vector<double> last_column(const fs::path& csv) {
  std::ifstream in(csv);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);
  std::vector<double> out;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    out.push_back(std::stod(line.substr(line.rfind(',') + 1)));
  }
  return out;
}

const std::string bin = RASR_BIN_DIR;

// Every entry of a checkpoint's zip, by name (the archive's timestamps aside, its content).
std::map<std::string, std::string> zip_entries(const fs::path& p) {
  int err = 0;
  zip_t* z = zip_open(p.c_str(), ZIP_RDONLY, &err);
  REQUIRE(z != nullptr);
  std::map<std::string, std::string> out;
  for (zip_int64_t i = 0; i < zip_get_num_entries(z, 0); ++i) {
    zip_stat_t st;
    REQUIRE(zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st) == 0);
    std::string data(st.size, '\0');
    zip_file_t* f = zip_fopen_index(z, static_cast<zip_uint64_t>(i), 0);
    REQUIRE(f != nullptr);
    REQUIRE(zip_fread(f, data.data(), st.size) == static_cast<zip_int64_t>(st.size));
    zip_fclose(f);
    out[st.name] = std::move(data);
  }
  zip_close(z);
  return out;
}

// Splits a line without quoted fields (CRLF dropped).
std::vector<std::string> fields_of(std::string line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  std::vector<std::string> out;
  std::size_t start = 0;
  for (std::size_t at; (at = line.find(',', start)) != std::string::npos; start = at + 1) out.push_back(line.substr(start, at - start));
  out.push_back(line.substr(start));
  return out;
}

std::string joined(const std::vector<std::string>& fields) {
  std::string out;
  for (const auto& f : fields) out += (out.empty() ? "" : ",") + f;
  return out + "\r\n";
}

}  // namespace

TEST_CASE("trained checkpoints evaluate identically through rasr-heads") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_train_heads_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path features = dir / "features.csv";
  REQUIRE(run(bin + "/rasr-synth --out " + (dir / "calib.csv").string() + " --features " + features.string() +
              " --feature-count 48 --rows 3000 --scenes 20 --seed 4") == 0);
  std::string log;
  const int rc = run(bin + "/rasr-fit --train-heads --features " + features.string() + " --out " +
                         (dir / "fit").string() + " --epochs 10 --holdout-fraction 0.25 --seed 1",
                     &log);
  INFO(log);
  REQUIRE(rc == 0);
  const fs::path heads = dir / "fit" / "heads";
  const std::vector<std::string> names = {"distance_head_a", "distance_head_b", "distance_head_c", "distance_head_d",
                                          "public_mlp"};
  std::string models;
  for (const auto& name : names) {
    REQUIRE(fs::exists(heads / (name + ".pt")));
    models += " --model " + (heads / (name + ".pt")).string();
    // Loads through the heads developer's reader (strict: every key used, sizes checked).
    REQUIRE_NOTHROW(rasr::io::load_distance_head(heads / (name + ".pt")));
  }
  REQUIRE(run(bin + "/rasr-heads --features " + features.string() + models + " --out " + (dir / "eval").string(),
              &log) == 0);
  for (const auto& name : names) {
    INFO(name);
    const auto torch_out = last_column(heads / ("predictions_" + name + ".csv"));
    const std::string short_name = rasr::io::head_name(heads / (name + ".pt"));
    const auto rasr_out = last_column(dir / "eval" / rasr::io::head_output_file(short_name));
    REQUIRE(torch_out.size() == 3000);
    REQUIRE(rasr_out.size() == torch_out.size());
    std::size_t off = 0;
    double worst = 0;
    for (std::size_t i = 0; i < torch_out.size(); ++i) {
      const double diff = std::abs(torch_out[i] - rasr_out[i]);
      worst = std::max(worst, diff);
      off += diff > 2e-4 + 1e-6 * std::abs(torch_out[i]);
    }
    INFO("worst difference " << worst);
    CHECK(off == 0);
  }
  // Training did something: the summary reports falling losses and a useful hold-out error.
  const auto summary = rasr::io::read_json_file(heads / "training_summary.json");
  REQUIRE(summary.size() == names.size());
  for (const auto& head : summary) {
    INFO(head.dump());
    CHECK(head["last_epoch_loss"].get<double>() < head["first_epoch_loss"].get<double>());
    CHECK(head["holdout_distance_rel_error"].get<double>() < 0.5);  // predicting 0 scores about 1
  }
  fs::remove_all(dir);
}

TEST_CASE("rasr-fit --train-heads needs a feature file") {
  std::string log;
  REQUIRE(run(bin + "/rasr-fit --train-heads --out " + (fs::temp_directory_path() / ("rasr_x_" + std::to_string(::getpid()))).string(), &log) != 0);
  CHECK(log.find("--features") != std::string::npos);
}

TEST_CASE("heads trained from a rasr-extract table take the descriptor's 422 inputs; status columns change no bit") {
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_train_heads_422_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto& descriptor = rasr::descriptor::feature_names();
  const std::vector<std::string> names(descriptor.begin(), descriptor.end());
  // The table as rasr-extract writes it (pair_table's header and line writer): failed rows, a
  // failure reason and a per-pair wall-clock timing that differs on every row.
  std::string extract_table = rasr::io::feature_table_header(names);
  // The same pairs with the status columns failure_reason and pair_wall_seconds removed and
  // another timing column appended.
  std::vector<std::string> header = fields_of(extract_table);
  header.erase(header.begin() + 9, header.begin() + 11);
  header.push_back("gpu_seconds");
  std::string other_table = joined(header);
  for (std::size_t i = 0; i < 240; ++i) {
    rasr::io::PairRow r;
    r.manifest_index = i;
    r.scene_id = "s" + std::to_string(i % 6);
    r.pair_id = std::to_string(i);
    r.json_rel_path = r.scene_id + "/" + r.pair_id + ".json";
    r.image_a = r.scene_id + "/a.jpeg";
    r.image_b = r.scene_id + "/b" + std::to_string(i % 9) + ".jpeg";
    const int step = static_cast<int>((i * 37) % 121) - 60;
    r.heading_num = 4.0 * step;
    r.range_num = -step / 2.0;
    r.is_valid = i % 17 != 5;
    r.failure_reason = r.is_valid ? "" : "image:InputError:missing";
    r.pair_wall_seconds = 1.5 + 0.013 * static_cast<double>(i);
    if (r.is_valid) {
      for (std::size_t j = 0; j < names.size(); ++j)
        r.features.push_back(std::sin(0.01 * static_cast<double>(j + 1) * r.range_num) + 0.1 * static_cast<double>((i * j) % 7));
    }
    const std::string line = rasr::io::feature_table_line(r, names.size());
    extract_table += line;
    std::vector<std::string> f = fields_of(line);
    f.erase(f.begin() + 9, f.begin() + 11);
    f.push_back(std::to_string(0.2 + 0.07 * static_cast<double>(i % 11)));
    other_table += joined(f);
  }
  {
    std::ofstream(dir / "extract.csv", std::ios::binary) << extract_table;
    std::ofstream(dir / "other.csv", std::ios::binary) << other_table;
  }
  rasr::fit::HeadTrainingOptions o;
  o.epochs = 2;
  o.batch_size = 64;
  o.hidden_dim = 8;
  o.depth = 1;
  o.write_predictions = false;
  o.progress = false;
  rasr::fit::train_heads_from_csv(dir / "extract.csv", dir / "a", o);
  rasr::fit::train_heads_from_csv(dir / "other.csv", dir / "b", o);
  for (const char* name : {"distance_head_a", "distance_head_b", "distance_head_c", "distance_head_d", "public_mlp"}) {
    INFO(name);
    const fs::path a = dir / "a" / (std::string(name) + ".pt"), b = dir / "b" / (std::string(name) + ".pt");
    const auto head = rasr::io::load_distance_head(a);
    CHECK(head.feature_names() == names);  // 422, in descriptor order: what a Navigator feeds
    const auto ea = zip_entries(a), eb = zip_entries(b);
    CHECK(ea.size() > 3);
    CHECK(ea == eb);  // not one trained bit depends on the status columns
  }
  // Progress goes to the options' sink, nothing to stderr.
  rasr_test::LogCapture log;
  rasr::fit::HeadTrainingOptions logged = o;
  logged.progress = true;
  logged.log = log.sink();
  log.run([&] { rasr::fit::train_heads_from_csv(dir / "other.csv", dir / "logged", logged); });
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "reading other.csv: "));
  CHECK(rasr_test::LogCapture::any_starts_with(log.given, "training distance_head_a: "));
  CHECK(log.defaults.empty());
  CHECK(log.stderr_text.empty());
  // LibTorch's own refusal (a negative layer width) leaves as a DependencyError naming the table.
  rasr::fit::HeadTrainingOptions negative = o;
  negative.hidden_dim = -1;
  try {
    rasr::fit::train_heads_from_csv(dir / "other.csv", dir / "negative", negative);
    FAIL("no error");
  } catch (const rasr::Error& e) {
    CHECK(e.kind() == rasr::ErrorKind::dependency);
    CHECK_THAT(e.what(), Catch::StartsWith((dir / "other.csv").string() + ": fit::train_heads_from_csv: LibTorch (c10::Error): "));
  }
  // The columns a checkpoint names can be given instead: a table lacking one of them is refused.
  o.feature_names = std::vector<std::string>{names[0], names[1], "pair_wall_seconds"};
  CHECK_THROWS_WITH(rasr::fit::train_heads_from_csv(dir / "other.csv", dir / "c", o), Catch::Contains("pair_wall_seconds"));
  o.feature_names.reset();
  // A descriptor table missing a descriptor column is refused, naming it.
  std::string cut = extract_table;
  cut.replace(cut.find("," + names[7] + ","), names[7].size() + 2, ",renamed,");
  { std::ofstream(dir / "cut.csv", std::ios::binary) << cut; }
  CHECK_THROWS_WITH(rasr::fit::train_heads_from_csv(dir / "cut.csv", dir / "d", o),
                    Catch::Contains("cut.csv") && Catch::Contains("1 of the 422 descriptor columns") &&
                        Catch::Contains(names[7]));
  fs::remove_all(dir);
}

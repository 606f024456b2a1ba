// Heads trained by rasr-fit --train-heads load through rasr's checkpoint reader and evaluate
// through rasr-heads exactly as LibTorch evaluated them after training.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "rasr/io/config.hpp"
#include "rasr/io/head_files.hpp"

namespace fs = std::filesystem;

namespace {

int run(const std::string& command, std::string* output = nullptr) {
  const fs::path log = fs::temp_directory_path() / "rasr_test_fit_train_heads.log";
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

}  // namespace

TEST_CASE("trained checkpoints evaluate identically through rasr-heads") {
  const fs::path dir = fs::temp_directory_path() / "rasr_test_fit_train_heads";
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
  REQUIRE(run(bin + "/rasr-fit --train-heads --out " + (fs::temp_directory_path() / "rasr_x").string(), &log) != 0);
  CHECK(log.find("--features") != std::string::npos);
}

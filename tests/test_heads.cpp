// Distance heads: golden agreement with the PyTorch reference on the fixture features, the
// feature semantics (column lookup by name, invalid rows, bad cells), and clear errors.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/heads.hpp"
#include "rasr/formats/checkpoint.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/feature_table.hpp"
#include "rasr/io/head_files.hpp"
#include "build_paths.hpp"

namespace fs = std::filesystem;
using rasr::io::DistanceHead;

namespace {

const fs::path kHeads = fs::path(RASR_TEST_DATA) / "heads";
const fs::path kRelease = fs::path(RASR_SOURCE_DIR) / "models" / "rasr-pairuav-2026";
constexpr double kTolerance = 2e-4;  // metres, FIXTURES.md

struct Expected {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> metadata;
  std::vector<double> range;
};

Expected read_expected(const fs::path& p) {
  rasr::io::CsvReader csv(p);
  Expected e;
  e.header = csv.header();
  const std::size_t pred = csv.require_column("range_pred");
  while (csv.next()) {
    std::vector<std::string> meta;
    for (std::size_t i = 0; i < csv.header().size(); ++i) {
      if (i != pred) meta.emplace_back(csv.field(i));
    }
    e.metadata.push_back(std::move(meta));
    e.range.push_back(csv.number(pred));
  }
  return e;
}

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / ("rasr_test_heads_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ',')) out.push_back(f);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// Rewrites features.csv keeping the columns for which keep(name) holds, in `order` (indices).
fs::path rewrite_features(const std::string& name, const std::function<bool(const std::string&)>& keep,
                          bool reverse_columns = false) {
  std::ifstream in(kHeads / "features.csv");
  const fs::path out_path = temp_dir() / name;
  std::ofstream out(out_path);
  std::string line;
  std::vector<std::size_t> cols;
  bool header = true;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto f = split(line);
    if (header) {
      for (std::size_t i = 0; i < f.size(); ++i) {
        if (keep(f[i])) cols.push_back(i);
      }
      if (reverse_columns) std::reverse(cols.begin(), cols.end());
      header = false;
    }
    for (std::size_t k = 0; k < cols.size(); ++k) out << (k ? "," : "") << f.at(cols[k]);
    out << "\n";
  }
  return out_path;
}

double max_error(const DistanceHead& head, const fs::path& features, const Expected& expected) {
  const auto table = rasr::io::read_feature_table(features, head.feature_names());
  REQUIRE(static_cast<std::size_t>(table.rows()) == expected.range.size());
  const auto pred = head.predict(table.values, 2, 64);
  double worst = 0;
  for (Eigen::Index r = 0; r < table.rows(); ++r) {
    worst = std::max(worst, std::fabs(static_cast<double>(pred[r]) - expected.range[r]));
  }
  return worst;
}

}  // namespace

TEST_CASE("Every fixture head reproduces its expected CSV", "[heads][golden]") {
  struct Case {
    fs::path checkpoint;
    std::string expected;
    std::string family;
  };
  const std::vector<Case> cases = {
      {kHeads / "hierarchical.pt", "expected_hierarchical.csv", "hierarchical_bucket_residual"},
      {kHeads / "specialist.pt", "expected_specialist.csv", "direct_residual_regression"},
      {kHeads / "bucket_hybrid.pt", "expected_bucket_hybrid.csv", "bucket_hybrid"},
      {kHeads / "public_mlp.pt", "expected_public_mlp.csv", "public_mlp"},
      {kRelease / "distance_head_c.pt", "expected_release_head_c.csv", "bucket_hybrid"},
  };
  // Both product kernels: Eigen's everywhere, AVX2/FMA where the CPU has it.
  const auto kernel = GENERATE(rasr::heads::Kernel::eigen, rasr::heads::Kernel::avx2_fma);
  rasr::heads::set_kernel(kernel);
  INFO("kernel " << rasr::heads::kernel_name(rasr::heads::active_kernel()));
  if (kernel == rasr::heads::Kernel::avx2_fma && rasr::heads::active_kernel() != kernel) {
    WARN("this CPU has no AVX2/FMA: only the Eigen kernel is tested");
  }
  for (const auto& c : cases) {
    INFO(c.checkpoint.string());
    const DistanceHead head = rasr::io::load_distance_head(c.checkpoint);
    CHECK(head.family() == c.family);
    CHECK(head.input_dim() == 422);
    const Expected expected = read_expected(kHeads / c.expected);
    REQUIRE(expected.range.size() == 400);

    const auto table = rasr::io::read_feature_table(kHeads / "features.csv", head.feature_names());
    REQUIRE(table.rows() == 400);
    // Batched over two threads in small blocks (a partial last block included).
    const auto batch = head.predict(table.values, 2, 48);
    double worst = 0, worst_one = 0;
    int differing_bits = 0;
    for (Eigen::Index r = 0; r < table.rows(); ++r) {
      worst = std::max(worst, std::fabs(static_cast<double>(batch[r]) - expected.range[r]));
      // The single-row path gives the same numbers: the same bits with the AVX2/FMA kernel,
      // whatever the row's place in its block (the navigator predicts one row, the tools blocks).
      const float one = head.predict_one(table.values.row(r).data());
      if (one != batch[r]) ++differing_bits;
      worst_one = std::max(worst_one, std::fabs(static_cast<double>(one) - expected.range[r]));
      // Metadata columns carried through as text.
      for (std::size_t m = 0; m < table.metadata_width && m < expected.metadata[r].size(); ++m) {
        REQUIRE(table.meta(r, m) == expected.metadata[r][m]);
      }
    }
    INFO("max |d| batch " << worst << ", single row " << worst_one);
    CHECK(worst <= kTolerance);
    CHECK(worst_one <= kTolerance);
    if (rasr::heads::active_kernel() == rasr::heads::Kernel::avx2_fma) CHECK(differing_bits == 0);
  }
  rasr::heads::set_kernel(rasr::heads::Kernel::automatic);
}

TEST_CASE("bucket_hybrid.pt lists its features in another order than the file", "[heads]") {
  const DistanceHead hybrid = rasr::io::load_distance_head(kHeads / "bucket_hybrid.pt");
  const DistanceHead release = rasr::io::load_distance_head(kRelease / "distance_head_c.pt");
  CHECK(hybrid.feature_names() != release.feature_names());
  // Columns reversed in the file: by-name lookup gives the same predictions.
  const fs::path reversed = rewrite_features("reversed.csv", [](const std::string&) { return true; }, true);
  const Expected expected = read_expected(kHeads / "expected_bucket_hybrid.csv");
  CHECK(max_error(hybrid, reversed, expected) <= kTolerance);
}

TEST_CASE("Single-row path bound to another column layout", "[heads]") {
  // The per-pair path: rows in the file's column order (not the checkpoint's), bound once.
  const DistanceHead head = rasr::io::load_distance_head(kHeads / "bucket_hybrid.pt");
  rasr::io::CsvReader csv(kHeads / "features.csv");
  const auto binding = head.bind(csv.header());
  const Expected expected = read_expected(kHeads / "expected_bucket_hybrid.csv");
  const std::size_t valid = csv.require_column("is_valid");
  std::vector<float> row(csv.header().size());
  double worst = 0;
  for (std::size_t r = 0; csv.next(); ++r) {
    const bool ok = rasr::io::is_valid_flag(csv.field(valid));
    for (std::size_t j = 0; j < row.size(); ++j) {
      double v = 0;
      // Non-finite values go in as they are: predict_one treats them as 0.
      row[j] = ok && rasr::io::try_parse_double(csv.field(j), v) ? static_cast<float>(v) : 0.0f;
    }
    worst = std::max(worst, std::fabs(head.predict_one(row.data(), binding) - expected.range[r]));
  }
  CHECK(worst <= kTolerance);
  CHECK_THROWS_WITH(head.bind({"pts3d_a_c0_mean"}), Catch::Contains("missing 421 required feature columns"));
}

TEST_CASE("Feature cells and rows follow the reference semantics", "[heads][features]") {
  using rasr::io::feature_value;
  CHECK(feature_value("1.5") == 1.5f);
  CHECK(feature_value(" -2e-3 ") == static_cast<float>(-2e-3));
  CHECK(feature_value("") == 0.0f);
  CHECK(feature_value("nan") == 0.0f);
  CHECK(feature_value("-inf") == 0.0f);
  CHECK(feature_value("Infinity") == 0.0f);
  CHECK(feature_value("1e400") == 0.0f);  // overflows to inf in Python
  CHECK(feature_value("abc") == 0.0f);
  CHECK(feature_value("0.1") == static_cast<float>(0.1));  // via double, as numpy assigns
  CHECK(rasr::io::is_valid_flag("True"));
  CHECK(rasr::io::is_valid_flag(" YES "));
  CHECK(rasr::io::is_valid_flag("1"));
  CHECK_FALSE(rasr::io::is_valid_flag("False"));
  CHECK_FALSE(rasr::io::is_valid_flag("0"));
  CHECK_FALSE(rasr::io::is_valid_flag(""));
  CHECK_FALSE(rasr::io::is_valid_flag("y"));

  const DistanceHead head = rasr::io::load_distance_head(kHeads / "specialist.pt");
  const auto table = rasr::io::read_feature_table(kHeads / "features.csv", head.feature_names());
  rasr::io::CsvReader csv(kHeads / "features.csv");
  const std::size_t valid = csv.require_column("is_valid");
  int invalid_rows = 0;
  for (Eigen::Index r = 0; csv.next(); ++r) {
    if (!rasr::io::is_valid_flag(csv.field(valid))) {
      ++invalid_rows;
      CHECK(table.values.row(r).isZero());
    } else {
      CHECK(table.values.row(r).allFinite());
    }
  }
  CHECK(invalid_rows == 5);
  CHECK(table.meta(0, 0) == "0");
}

TEST_CASE("A feature file missing columns names the file and the first missing columns", "[heads][errors]") {
  const DistanceHead head = rasr::io::load_distance_head(kRelease / "distance_head_c.pt");
  const fs::path p = rewrite_features("missing.csv", [](const std::string& n) {
    return n != "pts3d_a_c0_std" && n != "conf_a_p90" && n.rfind("desc_b_c23_", 0) != 0;
  });
  try {
    (void)rasr::io::read_feature_table(p, head.feature_names());
    FAIL("expected InputError");
  } catch (const rasr::InputError& e) {
    const std::string msg = e.what();
    INFO(msg);
    CHECK(msg.find(p.string()) != std::string::npos);
    CHECK(msg.find("missing 7 required feature columns") != std::string::npos);
    CHECK(msg.find("pts3d_a_c0_std") != std::string::npos);
    CHECK(msg.find("conf_a_p90") != std::string::npos);
  }
  // No is_valid column: every row counts as valid.
  const fs::path no_flag = rewrite_features("no_flag.csv", [](const std::string& n) { return n != "is_valid"; });
  const auto table = rasr::io::read_feature_table(no_flag, head.feature_names());
  CHECK_FALSE(table.values.row(0).isZero());
}

TEST_CASE("Broken head checkpoints give ConfigErrors naming the key", "[heads][errors]") {
  const fs::path file = kHeads / "hierarchical.pt";
  const rasr::formats::Value good = rasr::formats::load_torch_checkpoint(file);

  SECTION("a state dict missing a layer") {
    rasr::formats::Value ckpt = good;
    rasr::formats::Value state = ckpt.at("model_state_dict");
    REQUIRE(state.dict().erase("blocks.1.net.4.weight"));
    ckpt.dict().insert("model_state_dict", state);
    ckpt.set_location("", std::make_shared<const std::string>(file.string()));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "h"),
                      Catch::Contains(file.string()) &&
                          Catch::Contains("model_state_dict") &&
                          Catch::Contains("missing key 'blocks.1.net.4.weight'"));
  }
  SECTION("a whole residual block missing disagrees with args/depth") {
    rasr::formats::Value ckpt = good;
    rasr::formats::Value state = ckpt.at("model_state_dict");
    for (const char* k : {"net.0.weight", "net.0.bias", "net.1.weight", "net.1.bias", "net.4.weight", "net.4.bias"}) {
      REQUIRE(state.dict().erase(std::string("blocks.1.") + k));
    }
    ckpt.dict().insert("model_state_dict", state);
    ckpt.set_location("", std::make_shared<const std::string>(file.string()));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "h"),
                      Catch::Contains("args/depth") && Catch::Contains("says 2"));
  }
  SECTION("a misshapen tensor") {
    rasr::formats::Value ckpt = good;
    rasr::formats::Value state = ckpt.at("model_state_dict");
    const rasr::formats::Value bias = state.at("proj.bias");
    state.dict().insert("norm.bias", bias);  // 64 -> still 64: fine; break the width instead
    state.dict().insert("proj.bias", state.at("distance_bucket.bias"));
    ckpt.dict().insert("model_state_dict", state);
    ckpt.set_location("", std::make_shared<const std::string>(file.string()));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "h"),
                      Catch::Contains("model_state_dict/proj.bias") && Catch::Contains("expected shape [64]"));
  }
  SECTION("an unknown extra layer") {
    rasr::formats::Value ckpt = good;
    rasr::formats::Value state = ckpt.at("model_state_dict");
    state.dict().insert("extra.weight", state.at("proj.bias"));
    ckpt.dict().insert("model_state_dict", state);
    ckpt.set_location("", std::make_shared<const std::string>(file.string()));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "h"),
                      Catch::Contains("unexpected key") && Catch::Contains("extra.weight"));
  }
  SECTION("mean of the wrong length") {
    rasr::formats::Value ckpt = good;
    ckpt.dict().insert("mean", rasr::formats::Value::from_list({rasr::formats::Value::from_float(1.0)}));
    ckpt.set_location("", std::make_shared<const std::string>(file.string()));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "h"),
                      Catch::Contains(file.string() + ": mean") && Catch::Contains("422"));
  }
  SECTION("no known family") {
    rasr::formats::Value ckpt = rasr::formats::load_torch_checkpoint(kHeads / "specialist.pt");
    rasr::formats::Value state = ckpt.at("model_state_dict");
    REQUIRE(state.dict().erase("head.weight"));
    ckpt.dict().insert("model_state_dict", state);
    ckpt.set_location("", std::make_shared<const std::string>("specialist.pt"));
    CHECK_THROWS_WITH(rasr::io::distance_head_from_checkpoint(ckpt, "s"),
                      Catch::Contains("no known head family"));
  }
}

TEST_CASE("Head files: names and models directories", "[heads]") {
  CHECK(rasr::io::head_name("models/distance_head_c.pt") == "c");
  CHECK(rasr::io::head_name("x/hierarchical.pt") == "hierarchical");
  CHECK(rasr::io::head_output_file("c") == "distance_head_c.csv");
  const auto release = rasr::io::resolve_head_files(kRelease);
  REQUIRE(release.size() == 1);
  CHECK(release[0].filename() == "distance_head_c.pt");
  const auto fixtures = rasr::io::resolve_head_files(kHeads);
  CHECK(fixtures.size() == 4);
  CHECK_THROWS_AS(rasr::io::resolve_head_files(kHeads / "nope"), rasr::ConfigError);
  CHECK_THROWS_WITH(rasr::io::resolve_head_files(fs::path(RASR_TEST_DATA) / "calibration"),
                    Catch::Contains("no head checkpoints"));
}

TEST_CASE("Evaluator building blocks match their definitions", "[heads][math]") {
  using rasr::heads::Matrix;
  Matrix<float> x(2, 4);
  x << 1, 2, 3, 4, -1, 0, 0, 5;
  rasr::heads::LayerNorm<float> ln;
  ln.weight = rasr::heads::RowVector<float>::Constant(4, 2.0f);
  ln.bias = rasr::heads::RowVector<float>::Constant(4, 0.5f);
  Matrix<float> y = x;
  ln.apply(y);
  // Row 0: mean 2.5, var 1.25.
  CHECK(y(0, 0) == Approx(2.0 * (1 - 2.5) / std::sqrt(1.25 + 1e-5) + 0.5).epsilon(1e-6));
  Matrix<float> g(1, 3);
  g << -1.0f, 0.5f, 3.0f;
  rasr::heads::gelu_inplace(g);
  for (int i = 0; i < 3; ++i) {
    const double v = std::vector<double>{-1.0, 0.5, 3.0}[i];
    CHECK(g(0, i) == Approx(0.5 * v * (1 + std::erf(v / std::sqrt(2.0)))).epsilon(1e-6));
  }
  Matrix<float> s(1, 2);
  s << -2.0f, 1.0f;
  rasr::heads::silu_inplace(s);
  CHECK(s(0, 0) == Approx(-2.0 / (1 + std::exp(2.0))).epsilon(1e-6));
  CHECK(s(0, 1) == Approx(1.0 / (1 + std::exp(-1.0))).epsilon(1e-6));
}

TEST_CASE("AVX2/FMA product kernel agrees with Eigen on every tile shape", "[heads][math]") {
  using rasr::heads::Kernel;
  using rasr::heads::Matrix;
  rasr::heads::set_kernel(Kernel::avx2_fma);
  if (rasr::heads::active_kernel() != Kernel::avx2_fma) {
    rasr::heads::set_kernel(Kernel::automatic);
    WARN("no AVX2/FMA on this CPU: kernel comparison skipped");
    return;
  }
  std::srand(3);
  for (Eigen::Index in : {1, 7, 64, 422}) {
    for (Eigen::Index out : {1, 15, 16, 17, 18, 33}) {
      for (Eigen::Index rows : {1, 5, 6, 7, 13}) {
        INFO("in " << in << " out " << out << " rows " << rows);
        const Matrix<float> w = Matrix<float>::Random(out, in);
        const rasr::heads::RowVector<float> b = rasr::heads::RowVector<float>::Random(out);
        const auto lin = rasr::heads::Linear<float>::from_torch(w.data(), out, in, b.data());
        const Matrix<float> x = Matrix<float>::Random(rows, in);
        Matrix<float> fast, ref;
        rasr::heads::set_kernel(Kernel::avx2_fma);
        lin.forward(x, fast);
        rasr::heads::set_kernel(Kernel::eigen);
        lin.forward(x, ref);
        const Matrix<double> exact =
            (x.cast<double>() * w.cast<double>().transpose()).rowwise() + b.cast<double>();
        REQUIRE(fast.rows() == rows);
        REQUIRE(fast.cols() == out);
        CHECK((fast.cast<double>() - exact).cwiseAbs().maxCoeff() <= 1e-5 * (1.0 + static_cast<double>(in)));
        CHECK((ref.cast<double>() - exact).cwiseAbs().maxCoeff() <= 1e-5 * (1.0 + static_cast<double>(in)));
      }
    }
  }
  rasr::heads::set_kernel(Kernel::automatic);
}

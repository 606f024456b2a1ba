#include <catch2/catch.hpp>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>

#include "rasr/fit/pipeline.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/fit/synthetic.hpp"
#include "rasr/io/config.hpp"

using namespace rasr::fit;
namespace fs = std::filesystem;

namespace {

struct Benchmark {
  LabelledTable fit_rows, holdout;
  FitResult fit;
};

const Benchmark& benchmark() {
  static const Benchmark b = [] {
    SyntheticConfig config;
    config.rows = 30000;
    config.scenes = 60;
    config.seed = 2026;
    const LabelledTable all = SyntheticGenerator(config).table();
    const SceneSplit split = split_by_scene(all.scene, 0.3, 7);
    Benchmark out;
    out.fit_rows = all.subset(split.first);
    out.holdout = all.subset(split.second);
    out.fit = fit_calibration(out.fit_rows);
    return out;
  }();
  return b;
}

}  // namespace

TEST_CASE("on the synthetic benchmark full RASR beats global calibration on held-out scenes") {
  const Benchmark& b = benchmark();
  const Ablation ab = evaluate_ablation(b.fit, b.holdout);
  REQUIRE(ab.methods.size() == 9);  // five Table 2 rows, three additions, the protocol decoder
  const double full = ab.at("full_rasr").metrics.distance_rel_error;
  CHECK(full < ab.at("best_single_head").metrics.distance_rel_error);
  CHECK(full < ab.at("global_scale_calibration").metrics.distance_rel_error);
  CHECK(full < ab.at("uncalibrated_best_head").metrics.distance_rel_error);
  CHECK(ab.at("bucketed_stacking").metrics.distance_rel_error <
        ab.at("global_convex_stacking").metrics.distance_rel_error);
  // The heading transform helps the angle error.
  CHECK(ab.at("full_rasr").metrics.angle_rel_error < ab.at("raw_heading_predictor").metrics.angle_rel_error);
  // The full_rasr row is the fitted Calibration's output.
  std::vector<double> d, h;
  apply_calibration(b.fit.calibration(), b.holdout, d, h);
  REQUIRE(d == ab.at("full_rasr").distance);
  REQUIRE(h == ab.at("full_rasr").heading);
  REQUIRE_THROWS_AS(ab.at("nope"), rasr::InvalidArgument);
}

TEST_CASE("the protocol decoder is fitted, reported as an ablation row and saved as a config") {
  const Benchmark& b = benchmark();
  REQUIRE(b.fit.decoder_fit.has_value());
  const auto& d = *b.fit.decoder_fit;
  CHECK(d.decoded.final_score <= d.released.final_score);
  const Ablation ab = evaluate_ablation(b.fit, b.holdout);
  const AblationRow& row = ab.at("full_rasr_protocol_decoder");
  const rasr::Calibration decoded = b.fit.decoded_calibration();
  for (std::size_t i = 0; i < b.holdout.rows(); i += 97) {
    const rasr::Command cmd = decoded.command(b.holdout.row_candidates(i), b.holdout.heading_pred[i]);
    CHECK(row.distance[i] == cmd.distance_m);
    CHECK(row.heading[i] == cmd.heading_deg);
  }
  const fs::path dir = fs::temp_directory_path() / "rasr_test_fit_decoder";
  fs::remove_all(dir);
  save_fitted_config(dir, b.fit, nlohmann::json::object());
  const auto reloaded = rasr::io::load_calibration(dir / "lastmeter_config_decoder.json", dir / "heading_transform.json");
  REQUIRE(reloaded.decoder().enabled());
  CHECK(reloaded.decoder().protocol.heading_weight == d.decoder.heading_weight);
  CHECK_FALSE(rasr::io::load_calibration(dir / "lastmeter_config.json", dir / "heading_transform.json").decoder().enabled());
  const nlohmann::json report = report_json(b.fit, &ab, nlohmann::json::object());
  CHECK(report.contains("protocol_decoder"));
  fs::remove_all(dir);
}

TEST_CASE("per bucket the exact objective is never worse than SLSQP's") {
  const FitResult& fit = benchmark().fit;
  REQUIRE(fit.bucket_weights.size() == 7);
  std::size_t rows = 0;
  for (const auto& b : fit.bucket_weights) {
    REQUIRE(b.exact_objective >= 0);
    REQUIRE(b.slsqp_objective >= 0);
    CHECK(b.exact_objective <= b.slsqp_objective + 1e-12);
    REQUIRE(b.weights == fit.config.stacker.weights()[b.bucket]);
    rows += b.rows;
  }
  REQUIRE(rows == fit.rows);
  // Quantile cut points: buckets of (nearly) equal size.
  for (const auto& b : fit.bucket_weights) CHECK(b.rows == Approx(fit.rows / 7.0).margin(fit.rows * 0.02));
}

TEST_CASE("fitted configs round-trip through the released JSON format") {
  const Benchmark& b = benchmark();
  const fs::path dir = fs::temp_directory_path() / "rasr_test_fit_pipeline";
  fs::remove_all(dir);
  save_fitted_config(dir, b.fit, {{"test", true}});
  const rasr::Calibration loaded =
      rasr::io::load_calibration(dir / "lastmeter_config.json", dir / "heading_transform.json");
  const rasr::Calibration direct = b.fit.calibration();
  for (std::size_t i = 0; i < b.holdout.rows(); ++i) {
    const auto c = b.holdout.row_candidates(i);
    const rasr::Command x = loaded.command(c, b.holdout.heading_pred[i]);
    const rasr::Command y = direct.command(c, b.holdout.heading_pred[i]);
    REQUIRE(x.distance_m == y.distance_m);
    REQUIRE(x.heading_deg == y.heading_deg);
  }
  // Released keys are present, and re-serialising the loaded config gives the same JSON.
  const auto json = rasr::io::read_json_file(dir / "lastmeter_config.json");
  for (const char* key : {"stacker_candidate", "params", "segment_params", "head_names", "mode"}) REQUIRE(json.contains(key));
  REQUIRE(json["stacker_candidate"]["weights"].size() == 7);
  REQUIRE(json["segment_params"].contains("3_neg"));
  const auto reparsed = rasr::io::parse_calibration_config(json, "x");
  REQUIRE(rasr::io::to_json(reparsed) == json);
  const auto heading = rasr::io::read_json_file(dir / "heading_transform.json");
  for (const char* key : {"scale", "bias", "wrap"}) REQUIRE(heading.contains(key));
  fs::remove_all(dir);
}

TEST_CASE("explicit boundaries, the SLSQP solver and fallbacks") {
  SyntheticConfig config;
  config.rows = 4000;
  config.scenes = 8;
  const LabelledTable t = SyntheticGenerator(config).table();
  FitOptions options;
  options.boundaries = {10, 50, 200};  // the last bucket stays empty
  options.solver = WeightSolver::slsqp;
  options.compare_solvers = false;
  options.fit_baselines = false;
  const FitResult fit = fit_calibration(t, options);
  REQUIRE(fit.config.stacker.boundaries() == options.boundaries);
  REQUIRE(fit.bucket_weights[3].fallback);
  REQUIRE(fit.bucket_weights[3].rows == 0);
  REQUIRE(fit.bucket_weights[3].weights == fit.global_weights.weights);
  REQUIRE(fit.bucket_weights[0].exact_objective < 0);  // not run
  REQUIRE_THROWS_WITH(evaluate_ablation(fit, t), Catch::Contains("baselines"));
  options.boundaries = {10, 5};
  REQUIRE_THROWS_WITH(fit_calibration(t, options), Catch::Contains("strictly increasing"));
  options.boundaries.clear();
  options.gate = rasr::Gate::parse("head7");
  REQUIRE_THROWS_WITH(fit_calibration(t, options), Catch::Contains("head7"));
}

TEST_CASE("distance-bin comparison") {
  const Benchmark& b = benchmark();
  const Ablation ab = evaluate_ablation(b.fit, b.holdout);
  const BinComparison bins =
      compare_by_distance(b.holdout, ab.at("full_rasr").distance, ab.at("global_convex_stacking").distance);
  std::size_t total = 0;
  for (std::size_t j = 0; j < bins.counts.size(); ++j) {
    total += bins.counts[j];
    if (bins.counts[j]) CHECK(bins.reduction[j] == Approx(1 - bins.method_error[j] / bins.baseline_error[j]));
  }
  REQUIRE(total == b.holdout.rows());  // every |d| <= 132 falls in a bin
}

TEST_CASE("the ablation rows are Table 2's, defined as in the paper, then rasr's additions") {
  const Benchmark& b = benchmark();
  const Ablation ab = evaluate_ablation(b.fit, b.holdout);
  const char* paper[] = {"best_single_head", "global_scale_calibration", "bucketed_stacking", "raw_heading_predictor",
                         "full_rasr"};
  for (std::size_t k = 0; k < ab.methods.size(); ++k) {
    CAPTURE(ab.methods[k].key);
    CHECK(ab.methods[k].paper_row == (k < 5));
    if (k < 5) CHECK(ab.methods[k].key == paper[k]);
    CHECK_FALSE(ab.methods[k].name.empty());
    CHECK_FALSE(ab.methods[k].description.empty());
  }
  const LabelledTable& t = b.holdout;
  const AblationRow& full = ab.at("full_rasr");
  const AblationRow& raw_heading = ab.at("raw_heading_predictor");
  const AblationRow& best = ab.at("best_single_head");
  const AblationRow& global = ab.at("global_scale_calibration");
  const AblationRow& uncalibrated = ab.at("uncalibrated_best_head");
  const std::size_t h = b.fit.baselines.best_head;
  std::size_t off_grid = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) {
    const double transformed = b.fit.heading(t.heading_pred[i]);
    // The raw heading predictor row is full RASR with phi itself as the heading.
    REQUIRE(raw_heading.distance[i] == full.distance[i]);
    REQUIRE(raw_heading.heading[i] == t.heading_pred[i]);
    // Rows without the protocol-specific calibration still apply the heading transform.
    REQUIRE(full.heading[i] == transformed);
    REQUIRE(best.heading[i] == transformed);
    REQUIRE(global.heading[i] == transformed);
    REQUIRE(ab.at("bucketed_stacking").heading[i] == transformed);
    // The best single head is calibrated: a snapped affine of that head's candidate, on the
    // 2.5 m grid; the global scale calibration is the unsnapped affine of the same head.
    const auto& snap = b.fit.baselines.global_snapped;
    const double k = (best.distance[i] - snap.offset) / snap.step;
    REQUIRE(std::abs(k - std::round(k)) < 1e-9);
    REQUIRE(best.distance[i] == b.fit.baselines.global_snapped(t.candidate(i, h)));
    REQUIRE(global.distance[i] == b.fit.baselines.global_affine(t.candidate(i, h)));
    off_grid += std::abs(global.distance[i] / 2.5 - std::round(global.distance[i] / 2.5)) > 1e-6 ? 1 : 0;
    // The uncalibrated addition is the raw candidate with the raw heading.
    REQUIRE(uncalibrated.distance[i] == t.candidate(i, h));
    REQUIRE(uncalibrated.heading[i] == t.heading_pred[i]);
  }
  CHECK(off_grid > t.rows() / 2);
  // The report says which rows are Table 2's, which gate, cut points and solver were used, and
  // that the paper fits the stacker with SLSQP.
  const std::string md = report_markdown(b.fit, &ab, nlohmann::json{{"solver", "exact"}});
  CHECK_THAT(md, Catch::Contains("| Best single head (calibrated) |"));
  CHECK_THAT(md, Catch::Contains("| Raw heading predictor |"));
  CHECK_THAT(md, Catch::Contains("Global convex stacking *(rasr addition)*"));
  CHECK_THAT(md, Catch::Contains("gate `" + b.fit.config.stacker.gate().name() + "`"));
  CHECK_THAT(md, Catch::Contains(fmt::format("cut points [{:.4f}", b.fit.config.stacker.boundaries()[0])));
  CHECK_THAT(md, Catch::Contains("`exact` solver; the paper fits the stacker with SLSQP, which `--solver slsqp` does"));
  CHECK_THAT(report_markdown(b.fit, &ab, nlohmann::json{{"solver", "slsqp"}}),
             Catch::Contains("`slsqp` solver (SLSQP, as the paper fits the stacker)"));
  const nlohmann::json j = report_json(b.fit, &ab, nlohmann::json{{"solver", "exact"}});
  CHECK(j["ablation"]["methods"][0]["table2"] == true);
  CHECK(j["ablation"]["methods"][5]["table2"] == false);
  CHECK(j["fit"]["paper_solver"] == "slsqp");
}

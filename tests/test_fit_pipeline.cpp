#include <catch2/catch.hpp>
#include <unistd.h>

#include "address_space_cap.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>

#include "rasr/dependency_error.hpp"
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
  // Two Table 1 rows, six Table 2 rows, eight additions, the protocol decoder.
  REQUIRE(ab.methods.size() == 17);
  const double full = ab.at("full_rasr").metrics.distance_rel_error;
  // The demo's ordering (fixed seed): full RASR has the lowest distance error of the paper's rows
  // (the raw heading predictor shares its distance), and the raw heading predictor is worse in
  // angle only.
  for (const auto& m : ab.methods) {
    if (!m.paper_row || m.key == "full_rasr" || m.key == "raw_heading_predictor") continue;
    CAPTURE(m.key);
    CHECK(full < m.metrics.distance_rel_error);
  }
  CHECK(ab.at("raw_heading_predictor").metrics.distance_rel_error == full);
  CHECK(ab.at("full_rasr").metrics.angle_rel_error < ab.at("raw_heading_predictor").metrics.angle_rel_error);
  // Raw MASt3R geometry is far off; one affine recovers most of its metric scale (Table 1).
  CHECK(ab.at("raw_mast3r").metrics.distance_rel_error > 2 * ab.at("global_scale_calibration_t1").metrics.distance_rel_error);
  // The protocol-specific calibration helps the estimate it is fitted on.
  CHECK(ab.at("global_scale_calibration_calibrated").metrics.distance_rel_error <
        ab.at("global_scale_calibration").metrics.distance_rel_error);
  CHECK(full < ab.at("bucketed_stacking").metrics.distance_rel_error);
  CHECK(full < ab.at("uncalibrated_best_head").metrics.distance_rel_error);
  CHECK(ab.at("bucketed_stacking").metrics.distance_rel_error <
        ab.at("global_convex_stacking").metrics.distance_rel_error);
  // The full_rasr row is the fitted Calibration's output.
  std::vector<double> d, h;
  apply_calibration(b.fit.calibration(), b.holdout, d, h);
  REQUIRE(d == ab.at("full_rasr").distance);
  REQUIRE(h == ab.at("full_rasr").heading);
  REQUIRE_THROWS_AS(ab.at("nope"), rasr::InvalidArgument);
}

TEST_CASE("every calibrated and global row follows the candidates' scale (factors 0.2 to 5)") {
  // Heads trained elsewhere (another backbone, other units) differ by a common factor; every fit
  // that calibrates must find it. Multiplying all four candidates by k leaves the held-out error
  // of each calibrated row and each global row within 2%; the uncalibrated rows move with k.
  const Benchmark& b = benchmark();
  FitOptions options;
  options.compare_solvers = false;
  options.decoder_max_rows = 4000;
  auto scaled = [](LabelledTable t, double k) {
    for (double& c : t.candidates) c *= k;
    return t;
  };
  const Ablation reference = evaluate_ablation(fit_calibration(b.fit_rows, options), b.holdout);
  for (double k : {0.2, 0.45, 2.3, 5.0}) {
    const Ablation ab = evaluate_ablation(fit_calibration(scaled(b.fit_rows, k), options), scaled(b.holdout, k));
    REQUIRE(ab.methods.size() == reference.methods.size());
    for (std::size_t j = 0; j < ab.methods.size(); ++j) {
      const AblationRow& m = ab.methods[j];
      const double before = reference.methods[j].metrics.distance_rel_error;
      const double after = m.metrics.distance_rel_error;
      CAPTURE(k, m.key, before, after);
      REQUIRE(m.key == reference.methods[j].key);
      if (m.calibrated || m.key.rfind("global_scale_calibration", 0) == 0) {
        CHECK(std::abs(after - before) <= 0.02 * before);
      } else if (m.key != "raw_mast3r") {
        CHECK(std::abs(after - before) > 0.2 * before);  // the test sees a scale it should not undo
      }
    }
  }
}

TEST_CASE("self-pairs score (0, 0) in every row, as the runtime returns them") {
  const Benchmark& b = benchmark();
  LabelledTable t = b.holdout;
  t.self_pair.assign(t.rows(), 0);
  for (std::size_t i = 0; i < t.rows(); i += 50) t.self_pair[i] = 1;
  const Ablation ab = evaluate_ablation(b.fit, t);
  CHECK(ab.self_pairs == (t.rows() + 49) / 50);
  for (const auto& m : ab.methods) {
    CAPTURE(m.key);
    for (std::size_t i = 0; i < t.rows(); i += 50) {
      REQUIRE(m.distance[i] == 0.0);
      REQUIRE(m.heading[i] == 0.0);
    }
  }
  std::vector<double> d, h;
  apply_calibration(b.fit.calibration(), t, d, h);
  CHECK(d == ab.at("full_rasr").distance);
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
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_decoder_" + std::to_string(::getpid()));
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
  const fs::path dir = fs::temp_directory_path() / ("rasr_test_fit_pipeline_" + std::to_string(::getpid()));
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

TEST_CASE("the ablation rows are Tables 1 and 2's, defined as in the paper, then rasr's additions") {
  const Benchmark& b = benchmark();
  const Ablation ab = evaluate_ablation(b.fit, b.holdout);
  struct Paper {
    const char* key;
    int table;
    const char* row;
    bool calibrated;
  };
  const Paper paper[] = {{"raw_mast3r", 1, "Raw MASt3R, no calibration", false},
                         {"global_scale_calibration_t1", 1, "Global scale calibration", true},
                         {"global_scale_calibration", 2, "Global scale calibration", false},
                         {"global_scale_calibration_calibrated", 2, "Global scale calibration", true},
                         {"bucketed_stacking", 2, "Bucketed convex stacking", false},
                         {"full_rasr", 2, "Full RASR", true},
                         {"best_single_head", 2, "Best single head", true},
                         {"raw_heading_predictor", 2, "Raw heading predictor", true}};
  for (std::size_t k = 0; k < ab.methods.size(); ++k) {
    const AblationRow& m = ab.methods[k];
    CAPTURE(m.key);
    CHECK(m.paper_row == (k < 8));
    if (k < 8) {
      CHECK(m.key == paper[k].key);
      CHECK(m.paper_table == paper[k].table);
      CHECK(m.paper_name == paper[k].row);
      CHECK(m.calibrated == paper[k].calibrated);
      CHECK_FALSE(m.paper_states.empty());
      CHECK_FALSE(m.rasr_choice.empty());
    } else {
      CHECK(m.paper_table == 0);
    }
    CHECK_FALSE(m.name.empty());
    CHECK_FALSE(m.description.empty());
    CHECK_FALSE(m.proxy.empty());
  }
  const LabelledTable& t = b.holdout;
  const Baselines& base = b.fit.baselines;
  const rasr::ConvexStacker<double>& stacker = b.fit.config.stacker;
  const AblationRow& full = ab.at("full_rasr");
  const AblationRow& raw_heading = ab.at("raw_heading_predictor");
  const AblationRow& best = ab.at("best_single_head");
  const AblationRow& global = ab.at("global_scale_calibration");
  const AblationRow& global_cal = ab.at("global_scale_calibration_calibrated");
  const AblationRow& raw = ab.at("raw_mast3r");
  // u of the global rows is the global convex combination g; distance_geo and the best head beside it.
  CHECK(global.proxy.rfind("g (one convex mixture", 0) == 0);
  CHECK(ab.at("global_scale_calibration_best_head").proxy == t.head_names[base.best_head]);
  CHECK(ab.at("global_scale_calibration_geo").proxy == "distance_geo");
  REQUIRE(base.geo_affine);
  REQUIRE(base.global_weights == b.fit.global_weights.weights);
  const std::size_t h = base.best_head;
  const auto& cuts = base.best_head_boundaries;
  REQUIRE(cuts.size() == stacker.boundaries().size());
  std::size_t off_grid = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) {
    const double transformed = b.fit.heading(t.heading_pred[i]);
    const auto c = t.row_candidates(i);
    double g = 0;
    for (std::size_t m = 0; m < c.size(); ++m) g += c[m] * base.global_weights[m];
    // Raw MASt3R: the geometric distance and phi as they are.
    REQUIRE(raw.distance[i] == t.distance_geo[i]);
    REQUIRE(raw.heading[i] == t.heading_pred[i]);
    REQUIRE(ab.at("global_convex_stacking").distance[i] == g);
    REQUIRE(global.distance[i] == base.global_affine(g));
    REQUIRE(ab.at("global_scale_calibration_geo").distance[i] == (*base.geo_affine)(t.distance_geo[i]));
    off_grid += std::abs(global.distance[i] / 2.5 - std::round(global.distance[i] / 2.5)) > 1e-6 ? 1 : 0;
    // With the protocol-specific calibration: the regimes fitted on that estimate, snapped;
    // Table 1's global row is the same estimate.
    REQUIRE(global_cal.distance[i] ==
            (*base.global_regimes)(stacker.bucket(c), global.distance[i], rasr::candidate_spread(c)).distance);
    REQUIRE(ab.at("global_scale_calibration_t1").distance[i] == global_cal.distance[i]);
    REQUIRE(std::abs(global_cal.distance[i] / 2.5 - std::round(global_cal.distance[i] / 2.5)) < 1e-9);
    // The best single head replaces the pool: its own gate's bucket, its value, one segment.
    const double v = t.candidate(i, h);
    const auto bucket = static_cast<std::size_t>(std::upper_bound(cuts.begin(), cuts.end(), std::abs(v)) - cuts.begin());
    REQUIRE(best.distance[i] == (*base.best_head_regimes)(bucket, v, 0.0).distance);
    REQUIRE(best.distance[i] == (*base.best_head_regimes)(bucket, v, 1e6).distance);  // spread plays no part
    REQUIRE(ab.at("best_head_global_snap").distance[i] == base.best_head_snapped(v));
    // The raw heading predictor row is full RASR with phi itself as the heading.
    REQUIRE(raw_heading.distance[i] == full.distance[i]);
    REQUIRE(raw_heading.heading[i] == t.heading_pred[i]);
    // Rows without the protocol-specific calibration still apply the heading transform.
    for (const char* k : {"full_rasr", "best_single_head", "global_scale_calibration", "bucketed_stacking"}) {
      REQUIRE(ab.at(k).heading[i] == transformed);
    }
    REQUIRE(ab.at("uncalibrated_best_head").distance[i] == t.candidate(i, h));
    REQUIRE(ab.at("uncalibrated_best_head").heading[i] == t.heading_pred[i]);
  }
  CHECK(off_grid > t.rows() / 2);
  // One spread segment per cell of the best head's regimes.
  for (std::size_t bk = 0; bk < base.best_head_regimes->buckets(); ++bk)
    for (const auto& cell : base.best_head_regimes->cells()[bk]) CHECK_FALSE(cell.segments);
  // Without a geometric distance, Raw MASt3R and the distance_geo additions are absent.
  LabelledTable no_geo = b.fit_rows;
  no_geo.distance_geo.clear();
  FitOptions quick;
  quick.fit_decoder = false;
  quick.compare_solvers = false;
  const FitResult fit2 = fit_calibration(no_geo, quick);
  LabelledTable holdout2 = t;
  holdout2.distance_geo.clear();
  const Ablation ab2 = evaluate_ablation(fit2, holdout2);
  CHECK(ab2.methods.front().key == "global_scale_calibration_t1");
  CHECK(ab2.at("global_scale_calibration").proxy == global.proxy);
  CHECK_THROWS(ab2.at("raw_mast3r"));
  CHECK_THROWS(ab2.at("global_scale_calibration_geo"));
  // The report: each paper row with its table, row text and check mark; solver and cut points.
  const std::string md = report_markdown(b.fit, &ab, nlohmann::json{{"solver", "exact"}});
  CHECK_THAT(md, Catch::Contains("| 1 | Raw MASt3R, no calibration | no | distance_geo |"));
  CHECK_THAT(md, Catch::Contains("| 2 | Best single head (calibrated) | yes |"));
  CHECK_THAT(md, Catch::Contains("Global convex stacking *(rasr addition)*"));
  CHECK_THAT(md, Catch::Contains("gate `" + b.fit.config.stacker.gate().name() + "`"));
  CHECK_THAT(md, Catch::Contains(fmt::format("cut points [{:.4f}", b.fit.config.stacker.boundaries()[0])));
  CHECK_THAT(md, Catch::Contains("`exact` solver; the paper fits the stacker with SLSQP, which `--solver slsqp` does"));
  CHECK_THAT(report_markdown(b.fit, &ab, nlohmann::json{{"solver", "slsqp"}}),
             Catch::Contains("`slsqp` solver (SLSQP, as the paper fits the stacker)"));
  const nlohmann::json j = report_json(b.fit, &ab, nlohmann::json{{"solver", "exact"}});
  const auto& methods = j["ablation"]["methods"];
  for (int k : {0, 3}) {
    const auto& paper_row = methods[k]["paper"];
    CHECK(paper_row["table"] == (k == 0 ? 1 : 2));
    CHECK(paper_row["row"] == (k == 0 ? "Raw MASt3R, no calibration" : "Global scale calibration"));
    CHECK(paper_row["calibrated"] == (k == 3));
    CHECK(paper_row["states"] == ab.methods[k].paper_states);
    CHECK(paper_row["rasr_choice"] == ab.methods[k].rasr_choice);
  }
  CHECK_THAT(methods[2]["paper"]["rasr_choice"].get<std::string>(), Catch::Contains("u = g"));
  CHECK_THAT(md, Catch::Contains("| method | paper states | rasr chose |"));
  CHECK(methods[8]["paper"].is_null());
  CHECK(methods[8]["addition"] == true);
  CHECK(methods[6]["proxy"] == t.head_names[h]);
  CHECK(j["fit"]["paper_solver"] == "slsqp");
}

TEST_CASE("the paper protocol preset") {
  FitOptions o;
  apply_protocol(o, "paper");
  CHECK(o.solver == WeightSolver::slsqp);
  CHECK_FALSE(o.compare_solvers);
  CHECK(o.slsqp_max_evaluations == 300);
  CHECK(o.slsqp_ftol_abs == 1e-6);
  CHECK(o.gate.name() == "head0");
  CHECK(o.heading.snap_steps == std::vector<double>{20.0});
  CHECK_FALSE(o.normalise_candidate_scale);
  const auto j = protocol_json(o, "paper");
  // Every remaining choice is listed as rasr's, the angle floor among them.
  const auto& choices = j["rasr_choices"];
  REQUIRE(choices.size() >= 8);
  bool floor = false;
  for (const auto& c : choices) floor = floor || c.get<std::string>().find("angle metric's floor") != std::string::npos;
  CHECK(floor);
  CHECK_THAT(choices[0].get<std::string>(), Catch::Contains("{20} degrees"));
  FitOptions given = o;
  given.boundaries = paper_cut_points();
  CHECK(protocol_json(given, "paper")["cut_points"] == "explicit (the paper's)");
  CHECK(j["solver"] == "slsqp");
  CHECK_THAT(j["slsqp_tolerance"].get<std::string>(), Catch::Contains("1e-06"));
  CHECK_THAT(j["cut_points"].get<std::string>(), Catch::Contains("6 quantile cut points of |head0|"));
  FitOptions r;
  apply_protocol(r, "rasr");
  CHECK(r.solver == WeightSolver::exact);
  CHECK_THROWS_WITH(apply_protocol(r, "scipy"), Catch::Contains("scipy"));
}

#ifndef RASR_TEST_ASAN
TEST_CASE("plots: OpenCV's own failure leaves as a DependencyError naming the file") {
  // 200,000 buckets make a 970x11,200,150 canvas (33 GB): OpenCV's allocator refuses it with a
  // cv::Exception (insufficient memory) under the cap, whatever the heap holds.
  std::vector<double> cuts;
  for (int i = 0; i < 199999; ++i) cuts.push_back(i);
  const rasr::ConvexStacker<double> tall(rasr::Gate::parse("head0"), cuts,
                                         std::vector<std::vector<double>>(200000, {0.25, 0.25, 0.25, 0.25}));
  const fs::path png = fs::temp_directory_path() / ("rasr_test_fit_plot_" + std::to_string(::getpid()) + ".png");
  std::string error = "no error";
  {
    const rasr_test::AddressSpaceCap cap(64u << 20);
    if (!cap.ok() && rasr_test::AddressSpaceCap::emulated()) {
      WARN("the address-space cap is not in force under this emulator: no allocation failure to test");
      return;
    }
    REQUIRE(cap.ok());
    try {
      plot_weight_heatmap(png, tall, {"a", "b", "c", "d"});
    } catch (const rasr::Error& e) {
      error = std::string(rasr::class_name(e.kind())) + ": " + e.what();
    }
  }
  CHECK_THAT(error, Catch::StartsWith("DependencyError: " + png.string() +
                                      ": fit::plot_weight_heatmap: OpenCV (cv::Exception): ") &&
                        Catch::Contains("Insufficient memory"));
  CHECK_FALSE(fs::exists(png));
}
#endif

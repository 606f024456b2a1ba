// Protocol (label-manifold) decoder: nearest admissible PairUAV label under the weighted cost.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <filesystem>
#include <random>
#include <vector>

#include "rasr/calibration.hpp"
#include "rasr/calibrator.hpp"
#include "rasr/decoder.hpp"
#include "rasr/io/config.hpp"
#include "rasr/io/csv.hpp"
#include "rasr/io/paths.hpp"
#include "build_paths.hpp"

using rasr::DecoderSample;
using rasr::ProtocolDecoder;

TEST_CASE("the PairUAV label manifold", "[decoder]") {
  const rasr::ProtocolManifold<double> m;
  CHECK(m.size() == 529);
  CHECK(m.heading(0) == 0.0);
  CHECK(m.range(0) == 0.0);
  CHECK_FALSE(std::signbit(m.range(0)));
  CHECK(m.heading(1) == 4.0);
  CHECK(m.range(1) == -0.5);
  CHECK(m.heading(45) == -180.0);  // wrap180(180)
  CHECK(m.heading(-45) == -180.0);
  CHECK(m.heading(90) == 0.0);
  CHECK_FALSE(std::signbit(m.heading(-90)));
  CHECK(m.heading(264) == rasr::wrap180(1056.0));
  CHECK(m.range(-264) == 132.0);
}

TEST_CASE("every exact label decodes to itself", "[decoder]") {
  for (bool relative : {true, false}) {
    ProtocolDecoder<double> d;
    d.relative = relative;
    d.heading_weight = 0.7;
    for (int k = -264; k <= 264; ++k) {
      const auto r = d.decode(d.manifold.heading(k), d.manifold.range(k));
      INFO("k " << k << " relative " << relative);
      REQUIRE(r.k == k);
      CHECK(r.cost == 0.0);
      CHECK(r.decoded);
      CHECK(r.heading == d.manifold.heading(k));
      CHECK(r.distance == d.manifold.range(k));
    }
  }
}

TEST_CASE("heading pins the step modulo 90, distance picks the turn", "[decoder]") {
  ProtocolDecoder<double> d;
  d.relative = false;
  d.heading_weight = 10.0;  // a degree costs as much as 10 m
  d.distance_weight = 1.0;
  // Label k = 37: heading 148, range -18.5. A 1.2 degree heading error and a 9 m distance error
  // (far beyond the 0.5 m label spacing) still decode to it: k = 37 +- 90 are 45 m away.
  auto r = d.decode(149.2, -27.5);
  CHECK(r.k == 37);
  CHECK(r.heading == 148.0);
  CHECK(r.distance == -18.5);
  // The same heading with a distance near -63.5 m (k = 127 = 37 + 90) gives that label.
  r = d.decode(149.2, -60.0);
  CHECK(r.k == 127);
  CHECK(r.distance == -63.5);
  // Distance only: the nearest range.
  d.heading_weight = 0.0;
  CHECK(d.decode(100.0, 12.26).k == -25);  // range 12.5
  // Equal costs: the smaller |k| wins, then the smaller k.
  CHECK(d.decode(0.0, 0.25).k == 0);
  CHECK(d.decode(0.0, -0.25).k == 0);
}

TEST_CASE("relative costs follow the PairUAV errors", "[decoder]") {
  ProtocolDecoder<double> d;  // relative, both weights 1
  // e_d(k) normalised by max(|range(k)|, 0.5), e_h by max(|heading(k)|, 0.5).
  const double h = 10.0, dist = -3.0;
  const int k = 2;  // heading 8, range -1
  const double expected = std::abs(h - 8.0) / 8.0 + std::abs(dist + 1.0) / 1.0;
  CHECK(d.cost(k, h, dist) == Approx(expected).epsilon(1e-15));
  CHECK(d.cost(0, h, dist) == Approx(10.0 / 0.5 + 3.0 / 0.5).epsilon(1e-15));
}

TEST_CASE("max_cost keeps the released command for implausible pairs", "[decoder]") {
  ProtocolDecoder<double> d;
  d.relative = false;
  d.max_cost = 3.0;
  // heading 10 (k=2 or 2+90j), distance 30 m: every label is far on one of the two axes.
  const auto r = d.decode(10.0, 30.0, 20.0, 30.0);
  CHECK_FALSE(r.decoded);
  CHECK(r.heading == 20.0);
  CHECK(r.distance == 30.0);
  CHECK(r.cost > 3.0);
  const auto nan = d.decode(std::nan(""), 1.0, -40.0, 2.5);
  CHECK_FALSE(nan.decoded);
  CHECK(nan.distance == 2.5);
}

TEST_CASE("the decoder entry of the calibration config", "[decoder][config]") {
  using nlohmann::json;
  CHECK_FALSE(rasr::io::parse_decoder(json{{"kind", "grid_snap"}}, "c.json: /decoder").enabled());
  const json j = {{"kind", "protocol_manifold"}, {"heading_weight", 2.5}, {"distance_weight", 0.5},
                  {"max_cost", nullptr},         {"relative", false},    {"k_min", -10},
                  {"k_max", 10}};
  const auto choice = rasr::io::parse_decoder(j, "c.json: /decoder");
  REQUIRE(choice.enabled());
  CHECK(choice.protocol.heading_weight == 2.5);
  CHECK(choice.protocol.distance_weight == 0.5);
  CHECK(std::isinf(choice.protocol.max_cost));
  CHECK_FALSE(choice.protocol.relative);
  CHECK(choice.protocol.manifold.size() == 21);
  const auto again = rasr::io::parse_decoder(rasr::io::to_json(choice), "x");
  CHECK(again.protocol.heading_weight == 2.5);
  CHECK(again.protocol.manifold.k_max == 10);

  CHECK_THROWS_WITH(rasr::io::parse_decoder(json{{"kind", "nearest"}}, "c.json: /decoder"),
                    Catch::Contains("c.json: /decoder/kind") && Catch::Contains("nearest"));
  CHECK_THROWS_WITH(rasr::io::parse_decoder(json{{"kind", "protocol_manifold"}, {"heading_wieght", 1}}, "c.json: /decoder"),
                    Catch::Contains("/decoder/heading_wieght: unknown key"));
  CHECK_THROWS_WITH(rasr::io::parse_decoder(json{{"kind", "protocol_manifold"}, {"heading_weight", -1}}, "c.json: /decoder"),
                    Catch::Contains("heading_weight"));
  CHECK_THROWS_WITH(rasr::io::parse_decoder(json{{"kind", "protocol_manifold"}, {"k_min", 5}, {"k_max", 1}}, "c.json: /decoder"),
                    Catch::Contains("k_min"));
  CHECK_THROWS_AS(rasr::io::parse_decoder(json{{"kind", "protocol_manifold"}, {"relative", 1}}, "c"), rasr::ConfigError);
  CHECK_THROWS_AS(rasr::io::parse_decoder(json::array(), "c"), rasr::ConfigError);
}

namespace {

// A synthetic calibration set: labels on the manifold, estimates with the released method's
// kind of errors (heading within a degree or two, distance within a few per cent), and the
// released snaps (2.5 m and 20 degrees) as the fallback.
std::vector<DecoderSample<double>> make_samples(std::size_t n, unsigned seed, double outlier_share) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> step(-264, 264);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const rasr::ProtocolManifold<double> m;
  std::vector<DecoderSample<double>> out;
  for (std::size_t i = 0; i < n; ++i) {
    const int k = step(rng);
    DecoderSample<double> s;
    s.true_heading = m.heading(k);
    s.true_distance = m.range(k);
    s.heading = rasr::wrap180(s.true_heading + 0.8 * g(rng));
    s.distance = s.true_distance * (1.0 + 0.03 * g(rng)) + 0.3 * g(rng);
    if (u(rng) < outlier_share) s.heading = rasr::wrap180(s.heading + 90.0 + 60.0 * u(rng));  // a wrong heading
    s.fallback_heading = rasr::wrap180(rasr::snap_to_grid(s.heading, 20.0));
    s.fallback_distance = rasr::snap_to_grid(s.distance, 2.5);
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST_CASE("fitting the decoder on a calibration set beats the released snaps", "[decoder][fit]") {
  const auto calibration = make_samples(1500, 42, 0.05);
  rasr::DecoderFitOptions options;
  options.exp_step = 0.5;
  const auto fit = rasr::fit_protocol_decoder(calibration, options);
  INFO("decoded " << fit.decoded.final_score << " released " << fit.released.final_score);
  CHECK(fit.decoded.count == 1500);
  CHECK(fit.decoded.final_score < fit.released.final_score);
  CHECK(fit.decoder.heading_weight > 0);
  CHECK(fit.decoded_rows > 0);
  CHECK(fit.decoded_rows <= 1500);

  // The grid search's choice is the best of its grid: no grid point scores lower.
  for (double e = options.min_exp; e <= options.max_exp + 1e-9; e += options.exp_step) {
    ProtocolDecoder<double> d = fit.decoder;
    d.heading_weight = std::pow(10.0, e);
    d.max_cost = std::numeric_limits<double>::infinity();
    rasr::MetricsAccumulator acc;
    for (const auto& s : calibration) {
      const auto r = d.decode(s.heading, s.distance, s.fallback_heading, s.fallback_distance);
      acc.add(r.heading, r.distance, s.true_heading, s.true_distance);
    }
    CHECK(acc.result().final_score >= fit.decoded.final_score - 1e-15);
  }

  // It generalises: on fresh pairs from the same distribution it still beats the snaps.
  const auto held_out = make_samples(1500, 7, 0.05);
  rasr::MetricsAccumulator decoded, released;
  for (const auto& s : held_out) {
    const auto r = fit.decoder.decode(s.heading, s.distance, s.fallback_heading, s.fallback_distance);
    decoded.add(r.heading, r.distance, s.true_heading, s.true_distance);
    released.add(s.fallback_heading, s.fallback_distance, s.true_heading, s.true_distance);
  }
  CHECK(decoded.result().final_score < released.result().final_score);
  CHECK_THROWS_AS(rasr::fit_protocol_decoder(std::vector<DecoderSample<double>>{}), rasr::InvalidArgument);
}

// ----- selected in the calibration config ----------------------------------------------------


namespace {

struct FixtureRows {
  std::vector<std::array<double, 4>> candidates;
  std::vector<double> phi;
};

// The calibration fixture's candidates and headings (20,118 rows).
const FixtureRows& fixture_rows() {
  static const FixtureRows rows = [] {
    const std::filesystem::path dir = std::filesystem::path(RASR_TEST_DATA) / "calibration";
    FixtureRows r;
    rasr::io::CsvReader heading(dir / "heading_predictions.csv");
    const std::size_t hc = heading.require_column("heading_pred");
    std::vector<rasr::io::CsvReader> heads;
    for (const char* name : {"distance_head_a.csv", "distance_head_b.csv", "distance_head_c.csv", "distance_head_d.csv"}) {
      heads.emplace_back(dir / name);
    }
    while (heading.next()) {
      std::array<double, 4> c{};
      for (std::size_t h = 0; h < 4; ++h) {
        REQUIRE(heads[h].next());
        c[h] = heads[h].number(heads[h].require_column("range_pred"));
      }
      r.candidates.push_back(c);
      r.phi.push_back(heading.number(hc));
    }
    return r;
  }();
  return rows;
}

nlohmann::json release_config() {
  return rasr::io::read_json_file(rasr::io::release_dir() / "lastmeter_config.json");
}

rasr::Calibration calibration_from(const nlohmann::json& config) {
  auto parsed = rasr::io::parse_calibration_config(config, "lastmeter_config.json");
  const auto heading = rasr::io::load_heading_transform(rasr::io::release_dir() / "heading_transform.json");
  rasr::Calibration c(parsed.stacker, parsed.regimes, heading, parsed.head_names);
  c.set_decoder(parsed.decoder);
  return c;
}

}  // namespace

TEST_CASE("no decoder entry, or grid_snap, is the released behaviour", "[decoder][config]") {
  const auto released = rasr::io::load_release_calibration();
  CHECK_FALSE(released.decoder().enabled());
  auto j = release_config();
  j["decoder"] = {{"kind", "grid_snap"}};
  const auto explicit_snap = calibration_from(j);
  CHECK_FALSE(explicit_snap.decoder().enabled());
  const auto& rows = fixture_rows();
  REQUIRE(rows.phi.size() == 20118);
  for (std::size_t i = 0; i < rows.phi.size(); ++i) {
    const auto a = released.command(rasr::Span<double>(rows.candidates[i]), rows.phi[i]);
    const auto b = explicit_snap.command(rasr::Span<double>(rows.candidates[i]), rows.phi[i]);
    REQUIRE(a.distance_m == b.distance_m);
    REQUIRE(a.heading_deg == b.heading_deg);
  }
  // The file form round-trips without inventing an entry.
  const auto config = rasr::io::parse_calibration_config(release_config(), "lastmeter_config.json");
  CHECK_FALSE(rasr::io::to_json(config).contains("decoder"));
}

TEST_CASE("a protocol_manifold decoder entry decodes every command onto the label manifold", "[decoder][config]") {
  auto j = release_config();
  j["decoder"] = {{"kind", "protocol_manifold"}, {"heading_weight", 3.0}, {"distance_weight", 1.0}};
  const auto cal = calibration_from(j);
  REQUIRE(cal.decoder().enabled());
  const auto released = rasr::io::load_release_calibration();
  const rasr::ProtocolManifold<double> m;
  const auto& rows = fixture_rows();
  std::size_t changed = 0;
  for (std::size_t i = 0; i < rows.phi.size(); i += 7) {
    rasr::Calibration::Trace trace;
    const auto cmd = cal.command(rasr::Span<double>(rows.candidates[i]), rows.phi[i], &trace);
    REQUIRE(trace.decoded);
    // On the manifold: heading wrap180(4k), distance -k/2.
    CHECK(cmd.heading_deg == m.heading(trace.label_step));
    CHECK(cmd.distance_m == m.range(trace.label_step));
    // The decoder saw the unsnapped continuous estimate.
    const auto& rule = cal.regimes().rule(trace.bucket, trace.stacked, trace.spread);
    const double h = rasr::wrap180(rows.phi[i] * cal.heading_transform().scale + cal.heading_transform().bias);
    CHECK(trace.label_step == cal.decoder().protocol.decode(h, rule.affine(trace.stacked)).k);
    const auto r = released.command(rasr::Span<double>(rows.candidates[i]), rows.phi[i]);
    if (r.distance_m != cmd.distance_m || r.heading_deg != cmd.heading_deg) ++changed;
  }
  CHECK(changed > 0);
  // distance() alone cannot decode: it says so instead of silently snapping.
  CHECK_THROWS_WITH(cal.distance(rasr::Span<double>(rows.candidates[0])), Catch::Contains("use command("));
  // Saved configs keep the entry.
  const auto config = rasr::io::parse_calibration_config(j, "lastmeter_config.json");
  const auto back = rasr::io::to_json(config);
  REQUIRE(back.contains("decoder"));
  CHECK(back["decoder"]["heading_weight"] == 3.0);
  CHECK_FALSE(config.metadata.contains("decoder"));
  // A broken entry names the file and the key.
  j["decoder"]["heading_weight"] = "heavy";
  CHECK_THROWS_WITH(rasr::io::parse_calibration_config(j, "lastmeter_config.json"),
                    Catch::Contains("lastmeter_config.json: /decoder/heading_weight"));
}

#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "rasr/fit/baseline.hpp"
#include "rasr/fit/synthetic.hpp"

using namespace rasr::fit;

TEST_CASE("the PairUAV grid: multiples of 5 and one less, |k| <= 264") {
  const auto steps = pairuav_steps();
  // |k| in {0} U {5j} (j = 1..52) U {5j - 1} (j = 1..53): 1 + 2 * (52 + 53).
  REQUIRE(steps.size() == 211);
  REQUIRE(steps.front() == -264);
  REQUIRE(steps.back() == 264);
  for (int k : {0, 4, 5, 9, 10, -14, 15, 259, 260, -264}) CHECK(on_pairuav_grid(k));
  for (int k : {1, 2, 3, 6, 8, -11, 263, 265, 269, 270}) CHECK_FALSE(on_pairuav_grid(k));
  CHECK(step_range(10) == -5.0);
  CHECK(step_heading(10) == 40.0);
  CHECK(step_heading(50) == -160.0);  // wrap180(200)
  CHECK(step_heading(-45) == 180.0 - 360.0);
}

TEST_CASE("synthetic rows are on the label manifold and deterministic") {
  SyntheticConfig config;
  config.rows = 3000;
  config.scenes = 30;
  config.seed = 11;
  const SyntheticGenerator gen(config);
  std::set<std::uint32_t> scenes;
  for (std::size_t i = 0; i < config.rows; ++i) {
    const SyntheticRow r = gen.row(i);
    REQUIRE(on_pairuav_grid(r.step));
    REQUIRE(r.range == -0.5 * r.step);
    REQUIRE(r.heading == rasr::wrap180(4.0 * r.step));
    REQUIRE(r.heading_pred >= -180.0);
    REQUIRE(r.heading_pred < 180.0);
    scenes.insert(r.scene);
    if (i > 0) REQUIRE(r.scene >= gen.scene_of(i - 1));  // contiguous scene blocks
  }
  REQUIRE(scenes.size() == 30);
  // Same seed, same values; another seed, other values; a row does not depend on the row count.
  SyntheticConfig bigger = config;
  bigger.rows = 6000;
  bigger.scenes = 60;
  const SyntheticGenerator gen2(config), other([&] { auto c = config; c.seed = 12; return c; }());
  const SyntheticRow a = gen.row(1234), b = gen2.row(1234), c = other.row(1234);
  REQUIRE(a.candidates == b.candidates);
  REQUIRE(a.heading_pred == b.heading_pred);
  REQUIRE(a.candidates != c.candidates);
  // Scene 0 keeps rows 0..99 in both configurations, so those rows agree bit for bit.
  REQUIRE(SyntheticGenerator(bigger).row(7).candidates == gen.row(7).candidates);
}

TEST_CASE("one global affine map leaves range-dependent residuals") {
  SyntheticConfig config;
  config.rows = 20000;
  config.scenes = 40;
  const LabelledTable t = SyntheticGenerator(config).table();
  std::vector<double> p(t.rows());
  for (std::size_t i = 0; i < t.rows(); ++i) p[i] = t.candidate(i, 0);
  const LinearMap map = fit_global_affine(p, t.range).map;
  // Mean signed relative residual of head a after the global map, near vs far.
  double near = 0, far = 0;
  std::size_t n_near = 0, n_far = 0;
  for (std::size_t i = 0; i < t.rows(); ++i) {
    const double a = std::abs(t.range[i]);
    const double rel = (map(p[i]) - t.range[i]) / std::max(a, 0.5) * (t.range[i] < 0 ? -1.0 : 1.0);
    if (a >= 3 && a <= 15) near += rel, ++n_near;
    if (a >= 100) far += rel, ++n_far;
  }
  near /= static_cast<double>(n_near);
  far /= static_cast<double>(n_far);
  CHECK(near - far > 0.05);  // over-reads near, under-reads far: no single scale fixes both
}

TEST_CASE("feature rows are noisy functions of the label") {
  SyntheticConfig config;
  config.rows = 2000;
  config.scenes = 10;
  config.feature_count = 12;
  const SyntheticGenerator gen(config);
  std::vector<float> f(12);
  double sxy = 0, sxx = 0, syy = 0, sx = 0, sy = 0;
  for (std::size_t i = 0; i < config.rows; ++i) {
    const SyntheticRow r = gen.row(i);
    gen.features(i, r, f.data());
    const double x = f[0], y = r.range;  // feature 0 is linear in the range
    sx += x, sy += y, sxy += x * y, sxx += x * x, syy += y * y;
  }
  const double n = static_cast<double>(config.rows);
  const double corr = (sxy - sx * sy / n) / std::sqrt((sxx - sx * sx / n) * (syy - sy * sy / n));
  CHECK(corr > 0.9);
  CHECK(SyntheticGenerator::feature_name(7) == "syn_feature_007");
}

TEST_CASE("invalid generator settings are rejected") {
  SyntheticConfig config;
  config.scenes = 0;
  REQUIRE_THROWS_AS(SyntheticGenerator(config), rasr::InvalidArgument);
  config.scenes = 10;
  config.rows = 5;
  REQUIRE_THROWS_WITH(SyntheticGenerator(config), Catch::Contains("scenes"));
}

TEST_CASE("distance_geo's sign is the synthetic pose fit's, not the label's") {
  // Far goals lie clearly ahead or behind: the pose gives the label's sign. Near ones are moved
  // across the view by the fit's position noise now and then, as a real pose fit's would be.
  SyntheticConfig config;
  config.rows = 20000;
  config.scenes = 40;
  const SyntheticGenerator gen(config);
  std::size_t near = 0, near_flipped = 0, far = 0, far_flipped = 0;
  for (std::size_t i = 0; i < config.rows; ++i) {
    const SyntheticRow r = gen.row(i);
    if (r.range == 0) continue;
    const bool flipped = (r.distance_geo < 0) != (r.range < 0);
    if (std::abs(r.range) <= 2.5) near += 1, near_flipped += flipped ? 1 : 0;
    if (std::abs(r.range) >= 20.0) far += 1, far_flipped += flipped ? 1 : 0;
  }
  REQUIRE(near > 200);
  CHECK(near_flipped > 0);  // a copy of the label would flip none
  CHECK(near_flipped < near / 10);
  CHECK(far_flipped == 0);
  // Each row's value is the rule applied to the row's pose: rebuild it from the row's stream.
  for (std::size_t i = 0; i < config.rows; i += 997) {
    const SyntheticRow r = gen.row(i);
    SplitMix geo_scene = SplitMix::stream(config.seed, 6, r.scene);
    SplitMix geo = SplitMix::stream(config.seed, 7, i);
    const double scale = 0.6 * std::exp(0.05 * geo_scene.normal());
    const double length = scale * std::pow(std::abs(r.range), 0.95) * (1.0 + 0.08 * geo.normal());
    const Eigen::Vector3d c = SyntheticGenerator::pose_fit_goal_centre(r.range, length, geo);
    CHECK(r.distance_geo == rasr::heading::geometric_signed_distance(c, Eigen::Vector3d::UnitY()));
    CHECK(std::abs(r.distance_geo) == Approx(std::hypot(c.x(), c.z())).epsilon(1e-12));
  }
}

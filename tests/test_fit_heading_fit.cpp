#include <catch2/catch.hpp>

#include "rasr/fit/heading_fit.hpp"
#include "rasr/fit/synthetic.hpp"

using namespace rasr::fit;

TEST_CASE("heading fit recovers a known snapped transform") {
  // phi = (h - 1.2) / 1.014 exactly for headings on the 4-degree PairUAV grid.
  std::vector<double> phi, h;
  for (int k : pairuav_steps()) {
    h.push_back(step_heading(k));
    phi.push_back((step_heading(k) - 1.2) / 1.014);
  }
  const HeadingFit fit = fit_heading_transform(phi, h);
  REQUIRE(fit.objective == 0.0);
  REQUIRE(fit.transform.snap_step.has_value());
  REQUIRE(*fit.transform.snap_step == 4.0);
  CHECK(fit.transform.scale == Approx(1.014).margin(0.002));
  REQUIRE(heading_objective(fit.transform, phi, h) == 0.0);
  REQUIRE(fit.per_step.size() == HeadingFitOptions{}.snap_steps.size());
}

TEST_CASE("heading fit beats the identity on noisy synthetic estimates") {
  SyntheticConfig config;
  config.rows = 8000;
  config.scenes = 20;
  const LabelledTable t = SyntheticGenerator(config).table();
  const HeadingFit fit = fit_heading_transform(t.heading_pred, t.heading);
  const double identity = heading_objective(rasr::HeadingTransform<double>{}, t.heading_pred, t.heading);
  CHECK(fit.objective < 0.9 * identity);
  REQUIRE(fit.objective == Approx(heading_objective(fit.transform, t.heading_pred, t.heading)));
  REQUIRE_THROWS_AS(fit_heading_transform({}, {}), rasr::InvalidArgument);
}

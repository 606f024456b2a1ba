#include <catch2/catch.hpp>

#include "rasr/fit/regime_fit.hpp"
#include "rasr/fit/synthetic.hpp"

using namespace rasr::fit;

namespace {

// Two buckets; bucket 0 positive rows need scale 1.04 / bias -0.5, negative ones 0.97 / +0.8;
// bucket 1 has only a few rows.
RegimeRows make_rows() {
  RegimeRows rows;
  SplitMix rng(1);
  for (int i = 0; i < 4000; ++i) {
    const bool pos = i % 2 == 0;
    const double d = (pos ? 1 : -1) * 2.5 * static_cast<double>(1 + rng.below(50));
    const double r = pos ? (d + 0.5) / 1.04 : (d - 0.8) / 0.97;
    rows.bucket.push_back(0);
    rows.stacked.push_back(r + 0.05 * rng.normal());
    rows.spread.push_back(rng.uniform());
    rows.truth.push_back(d);
  }
  for (int i = 0; i < 20; ++i) {
    rows.bucket.push_back(1);
    rows.stacked.push_back(100.0 + i);
    rows.spread.push_back(0.5);
    rows.truth.push_back(100.0 + i);
  }
  return rows;
}

}  // namespace

TEST_CASE("regime fit finds per-sign rules and falls back for small cells") {
  const RegimeRows rows = make_rows();
  RegimeFitOptions options;
  options.min_cell_rows = 100;
  options.min_segment_rows = 100;
  std::vector<RegimeFitEntry> report;
  const rasr::RegimeCalibrator<double> cal = fit_regimes(2, rows, options, &report);
  REQUIRE(cal.buckets() == 2);
  const auto& pos = cal.cells()[0][0];
  const auto& neg = cal.cells()[0][1];
  // On a 2.5 m grid several scales snap every row exactly; the two signs must still be told apart.
  CHECK(pos.params.scale == Approx(1.04).margin(0.025));
  CHECK(neg.params.scale == Approx(0.97).margin(0.025));
  CHECK(pos.params.scale - neg.params.scale > 0.03);
  REQUIRE(pos.segments.has_value());
  REQUIRE(pos.segments->std_cuts.size() == 2);
  REQUIRE(pos.segments->params.size() == 3);
  // Every fitted bucket-0 row comes out on its label.
  std::size_t exact = 0;
  for (std::size_t i = 0; i < 4000; ++i) exact += cal(0, rows.stacked[i], rows.spread[i]).distance == rows.truth[i];
  CHECK(exact > 3900);
  // Bucket 1 (20 rows) falls back to the all-rows rule, for both signs, without segments.
  REQUIRE_FALSE(cal.cells()[1][0].segments.has_value());
  bool saw_fallback = false;
  for (const auto& e : report)
    if (e.regime == "1") saw_fallback = e.fallback == "all";
  CHECK(saw_fallback);
  REQUIRE(report.front().regime == "all");
  REQUIRE(report.front().rows == rows.rows());
}

TEST_CASE("regime fit without segmentation and argument checks") {
  const RegimeRows rows = make_rows();
  RegimeFitOptions options;
  options.segments = 1;
  options.min_cell_rows = 100;
  const auto cal = fit_regimes(2, rows, options);
  REQUIRE_FALSE(cal.cells()[0][0].segments.has_value());
  REQUIRE_THROWS_WITH(fit_regimes(1, rows, options), Catch::Contains("bucket 1"));
  RegimeRows broken = rows;
  broken.spread.pop_back();
  REQUIRE_THROWS_AS(fit_regimes(2, broken, options), rasr::InvalidArgument);
}

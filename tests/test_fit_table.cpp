#include <catch2/catch.hpp>

#include "rasr/fit/table.hpp"

using namespace rasr::fit;

TEST_CASE("challenge metrics") {
  CHECK(relative_distance_error(12.0, 10.0) == Approx(0.2));
  CHECK(relative_distance_error(0.2, 0.0) == Approx(0.4));  // floor 0.5
  CHECK(relative_angle_error(-179.0, 179.0) == Approx(2.0 / 179.0));  // wraps
  CHECK(relative_angle_error(1.0, 0.0) == Approx(2.0));
  LabelledTable t;
  t.heads = 1;
  t.head_names = {"h"};
  t.scene_names = {"s"};
  for (int i = 0; i < 2; ++i) {
    t.scene.push_back(0);
    t.range.push_back(10.0);
    t.heading.push_back(90.0);
    t.heading_pred.push_back(0.0);
    t.candidates.push_back(0.0);
  }
  const Metrics m = score(t, {11.0, 10.0}, {90.0, 99.0});
  CHECK(m.distance_rel_error == Approx(0.05));
  CHECK(m.angle_rel_error == Approx(0.05));
  CHECK(m.final_error() == Approx(0.05));
  REQUIRE_THROWS_AS(score(t, {1.0}, {1.0}), rasr::InvalidArgument);
  const LabelledTable sub = t.subset({1});
  REQUIRE(sub.rows() == 1);
  REQUIRE_NOTHROW(sub.validate());
  t.heading.pop_back();
  REQUIRE_THROWS_AS(t.validate(), rasr::InvalidArgument);
}

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>

#include "rasr/calibration.hpp"
#include "rasr/calibrator.hpp"

using rasr::AffineSnap;
using rasr::RegimeCalibrator;
using rasr::snap_to_grid;

TEST_CASE("round half to even on exact ties") {
  CHECK(rasr::round_half_even(0.5) == 0.0);
  CHECK(rasr::round_half_even(1.5) == 2.0);
  CHECK(rasr::round_half_even(2.5) == 2.0);
  CHECK(rasr::round_half_even(3.5) == 4.0);
  CHECK(rasr::round_half_even(-0.5) == 0.0);
  CHECK(rasr::round_half_even(-1.5) == -2.0);
  CHECK(rasr::round_half_even(-2.5) == -2.0);
  CHECK(rasr::round_half_even(std::nextafter(0.5, 1.0)) == 1.0);
}

TEST_CASE("snap to the 2.5 m grid: ties at 0.5, 1.5, 2.5 steps go to the even step") {
  CHECK(snap_to_grid(1.25, 2.5) == 0.0);   // 0.5 steps
  CHECK(snap_to_grid(3.75, 2.5) == 5.0);   // 1.5 steps
  CHECK(snap_to_grid(6.25, 2.5) == 5.0);   // 2.5 steps
  CHECK(snap_to_grid(-3.75, 2.5) == -5.0);
  CHECK(snap_to_grid(-6.25, 2.5) == -5.0);
  CHECK(snap_to_grid(1.2500001, 2.5) == 2.5);
  CHECK(snap_to_grid(92.4, 2.5) == 92.5);
  // With an offset the grid is offset + k*step.
  CHECK(snap_to_grid(1.9, 2.5, 0.5) == 3.0);
  CHECK(snap_to_grid(0.4, 2.5, 0.5) == 0.5);
}

TEST_CASE("snapping never yields negative zero") {
  for (double x : {-0.0, -1e-9, -1.0, -1.25}) {
    const double s = snap_to_grid(x, 2.5);
    CHECK(s == 0.0);
    CHECK_FALSE(std::signbit(s));
  }
  const AffineSnap<double> rule{1.0, -0.3, 2.5, 0.0};
  CHECK_FALSE(std::signbit(rule(0.2)));
}

namespace {
RegimeCalibrator<double> two_bucket() {
  RegimeCalibrator<double>::Cells cells(2);
  cells[0][0].params = {1.0, 0.0, 2.5, 0.0};    // bucket 0 pos
  cells[0][1].params = {2.0, 0.0, 2.5, 0.0};    // bucket 0 neg
  cells[1][0].params = {1.0, 10.0, 2.5, 0.0};   // bucket 1 pos (replaced by segments)
  cells[1][1].params = {1.0, -10.0, 2.5, 0.0};  // bucket 1 neg
  rasr::SpreadSegments<double> seg;
  seg.std_cuts = {0.5, 1.0};
  seg.params = {{1.0, 100.0, 2.5, 0.0}, {1.0, 200.0, 2.5, 0.0}, {1.0, 300.0, 2.5, 0.0}};
  cells[1][0].segments = seg;
  return RegimeCalibrator<double>(cells);
}
}  // namespace

TEST_CASE("regime: sign is pos for r >= 0, segments by std cuts (count of cuts <= std)") {
  const auto cal = two_bucket();
  auto res = cal(0, 0.0, 0.0);
  CHECK(res.regime.positive);
  CHECK(res.distance == 0.0);
  res = cal(0, -5.0, 0.0);
  CHECK_FALSE(res.regime.positive);
  CHECK(res.distance == -10.0);
  CHECK_FALSE(res.regime.segment.has_value());
  // Segmented cell: spread exactly on a cut belongs to the upper segment.
  CHECK(cal(1, 5.0, 0.49).distance == 105.0);
  CHECK(cal(1, 5.0, 0.5).distance == 205.0);
  CHECK(cal(1, 5.0, 0.5).regime.segment == std::size_t{1});
  CHECK(cal(1, 5.0, 1.0).distance == 305.0);
  CHECK(cal(1, 5.0, 7.0).regime.segment == std::size_t{2});
  // The neg cell of bucket 1 has no segments: its own params apply whatever the spread.
  CHECK(cal(1, -5.0, 7.0).distance == -15.0);
  CHECK_THROWS_AS(cal(2, 1.0, 0.0), rasr::InvalidArgument);
}

TEST_CASE("regime validation") {
  RegimeCalibrator<double>::Cells cells(1);
  cells[0][0].params = {1.0, 0.0, 0.0, 0.0};
  cells[0][1].params = {1.0, 0.0, 2.5, 0.0};
  CHECK_THROWS_WITH(RegimeCalibrator<double>(cells), Catch::Contains("params.0.pos") && Catch::Contains("step"));
  cells[0][0].params.step = 2.5;
  rasr::SpreadSegments<double> seg;
  seg.std_cuts = {0.5};
  seg.params = {{1.0, 0.0, 2.5, 0.0}};
  cells[0][1].segments = seg;
  CHECK_THROWS_WITH(RegimeCalibrator<double>(cells), Catch::Contains("segment_params.0_neg") && Catch::Contains("std_cuts + 1"));
}

TEST_CASE("Calibration::command combines stacker, regimes and heading; self-pairs give (0, 0)") {
  const rasr::ConvexStacker<double> stacker(rasr::Gate::parse("head0"), {10.0}, {{0.5, 0.5}, {0.0, 1.0}});
  const rasr::Calibration cal(stacker, two_bucket(), rasr::HeadingTransform<double>{}, {"a", "b"});
  const double c[] = {3.0, 4.0};
  rasr::Calibration::Trace trace;
  const rasr::Command cmd = cal.command(rasr::Span<double>(c), 190.0, &trace);
  CHECK(trace.bucket == 0);
  CHECK(trace.stacked == 3.5);
  CHECK(cmd.distance_m == 2.5);
  CHECK(cmd.heading_deg == -170.0);
  const rasr::Command self = cal.command(rasr::Span<double>(c), 190.0, "scene/img_1.jpeg", "other\\img_1.jpeg");
  CHECK(self.distance_m == 0.0);
  CHECK(self.heading_deg == 0.0);
  CHECK(self.status == rasr::CommandStatus::same_view);
  CHECK(std::string(rasr::status_name(self.status)) == "same_view");
  CHECK_THROWS_WITH(rasr::Calibration(stacker, two_bucket(), {}, {"a", "b", "c"}), Catch::Contains("head_names lists 3"));
}

TEST_CASE("self-pair rule compares basenames, backslashes count as '/'") {
  CHECK(rasr::is_self_pair("scene0/img_00287.jpeg", "scene0\\img_00287.jpeg"));
  CHECK(rasr::is_self_pair("a/b/c.png", "c.png"));
  CHECK(rasr::is_self_pair(" x.png ", "dir\\x.png"));
  CHECK_FALSE(rasr::is_self_pair("scene0/img_1.jpeg", "scene0/img_2.jpeg"));
  CHECK_FALSE(rasr::is_self_pair("a/img.jpeg", "a/img.png"));
}

TEST_CASE("Calibration::command carries the continuous values, the spread and status ok; never NaN") {
  const rasr::ConvexStacker<double> stacker(rasr::Gate::parse("head0"), {10.0}, {{0.5, 0.5}, {0.0, 1.0}});
  rasr::HeadingTransform<double> transform;
  transform.scale = 1.014;
  transform.bias = 1.2;
  transform.snap_step = 20.0;
  const rasr::Calibration cal(stacker, two_bucket(), transform, {"a", "b"});
  const double c[] = {3.0, 4.0};
  rasr::Calibration::Trace trace;
  const rasr::Command cmd = cal.command(rasr::Span<double>(c), 31.0, &trace);
  CHECK(cmd.status == rasr::CommandStatus::ok);
  CHECK(cmd.ok());
  CHECK(cmd.candidate_spread_m == 0.5);  // population std of {3, 4}
  CHECK(cmd.candidate_spread_m == trace.spread);
  CHECK(cmd.heading_continuous_deg == Approx(1.014 * 31.0 + 1.2));
  CHECK(cmd.heading_deg == 40.0);  // 32.634 snaps to the 20-degree grid
  CHECK(cmd.distance_continuous_m == cal.continuous_distance(rasr::Span<double>(c)));
  CHECK(std::abs(cmd.distance_m - cmd.distance_continuous_m) <= 1.25);  // the 2.5 m grid
  CHECK(std::string(rasr::status_name(rasr::CommandStatus::degraded)) == "degraded");
  CHECK(std::string(rasr::status_name(rasr::CommandStatus::ok)) == "ok");

  const double bad[] = {3.0, std::nan("")};
  CHECK_THROWS_AS(cal.command(rasr::Span<double>(bad), 31.0), rasr::InputError);
  CHECK_THROWS_WITH(cal.command(rasr::Span<double>(bad), 31.0), Catch::Contains("candidate c2 is not finite"));
  CHECK_THROWS_WITH(cal.command(rasr::Span<double>(c), std::numeric_limits<double>::infinity()),
                    Catch::Contains("phi is not finite"));
}

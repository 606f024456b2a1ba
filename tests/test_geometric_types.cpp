// rasr/geometric_types.hpp: the geometric heading's Eigen-free values, and their conversions in
// rasr/geometric_heading.hpp.
#include <catch2/catch.hpp>

#include <Eigen/Core>

#include "rasr/geometric_heading.hpp"
#include "rasr/geometric_types.hpp"

namespace rh = rasr::heading;

TEST_CASE("Vector3: brace-initialised, read as x y z, converted to and from Eigen unchanged", "[heading][geometric]") {
  rh::GeometricOptions options;
  CHECK(options.vertical_axis == rh::Vector3(0, 1, 0));  // +y: OpenCV's down
  options.vertical_axis = {0, 0, 1};
  CHECK(options.vertical_axis.x() == 0.0);
  CHECK(options.vertical_axis.z() == 1.0);
  CHECK(options.vertical_axis != rh::Vector3(0, 1, 0));

  // Doubles that a float or a rounding would change survive both ways bit for bit.
  const Eigen::Vector3d e(0.1, -1.0 / 3.0, 1e-300);
  options.vertical_axis = e;
  CHECK(options.vertical_axis == e);
  CHECK(options.vertical_axis[1] == -1.0 / 3.0);
  const Eigen::Vector3d back = rh::to_eigen(options.vertical_axis);
  CHECK(back == e);
  CHECK(options.vertical_axis.data()[2] == 1e-300);

  rh::BodyPose pose{0.25, {3, 4, 0}, Eigen::Vector3d(0.6, 0.8, 0)};
  CHECK(pose.translation.y() == 4.0);
  CHECK(pose.direction.x() == 0.6);
}

TEST_CASE("summary: a GeometricHeading's numbers, each from its own field", "[heading][geometric]") {
  rh::GeometricHeading g;
  g.heading_deg = 271.5;
  g.distance_geo = -12.25;
  auto fill = [](rh::DirectionalYaw& d, double base) {
    d.yaw_deg = base;
    d.valid_points = static_cast<std::size_t>(base) + 1;
    d.inliers = static_cast<std::size_t>(base) + 2;
    d.consistent = static_cast<std::size_t>(base) + 3;
    d.fit.scale = base + 0.5;
    d.fit.rms_residual = base + 0.75;
    d.goal_centre = Eigen::Vector3d(base + 4, base + 5, base + 6);
    d.horizontal_distance = base + 7;
  };
  fill(g.ab, 10);
  fill(g.ba, 100);
  const rh::GeometricSummary s = rh::summary(g);
  CHECK(s.heading_deg == 271.5);
  CHECK(s.distance_geo == -12.25);
  for (const auto& [d, base] : {std::pair<const rh::GeometricSummary::Direction*, double>{&s.ab, 10.0}, {&s.ba, 100.0}}) {
    INFO("direction with base " << base);
    CHECK(d->yaw_deg == base);
    CHECK(d->valid_points == static_cast<std::size_t>(base) + 1);
    CHECK(d->inliers == static_cast<std::size_t>(base) + 2);
    CHECK(d->consistent == static_cast<std::size_t>(base) + 3);
    CHECK(d->scale == base + 0.5);
    CHECK(d->rms_residual == base + 0.75);
    CHECK(d->goal_centre == rh::Vector3(base + 4, base + 5, base + 6));
    CHECK(d->horizontal_distance == base + 7);
  }
}

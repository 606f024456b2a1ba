#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "rasr/stacker.hpp"

using rasr::ConvexStacker;
using rasr::Gate;
using Weights = std::vector<std::vector<double>>;

namespace {
ConvexStacker<double> three_bucket(Gate gate = Gate::parse("head0")) {
  return ConvexStacker<double>(gate, {10.0, 20.0}, Weights{{1, 0, 0}, {0, 1, 0}, {0.25, 0.25, 0.5}});
}
}  // namespace

TEST_CASE("bucket is the count of boundaries <= |gate| (searchsorted right)") {
  const auto s = three_bucket();
  CHECK(s.bucket_of(0.0) == 0);
  CHECK(s.bucket_of(9.999999) == 0);
  CHECK(s.bucket_of(10.0) == 1);  // exactly on a boundary goes up
  CHECK(s.bucket_of(-10.0) == 1);  // magnitude
  CHECK(s.bucket_of(std::nextafter(20.0, 0.0)) == 1);
  CHECK(s.bucket_of(20.0) == 2);
  CHECK(s.bucket_of(-1e9) == 2);
}

TEST_CASE("stacked distance is the bucket's convex combination") {
  const auto s = three_bucket();
  const double low[] = {5.0, 100.0, -3.0};
  auto r = s(rasr::Span<double>(low));
  CHECK(r.bucket == 0);
  CHECK(r.distance == 5.0);
  const double mid[] = {-15.0, 7.5, 1.0};
  r = s(rasr::Span<double>(mid));
  CHECK(r.bucket == 1);
  CHECK(r.distance == 7.5);
  const double high[] = {40.0, 20.0, -10.0};
  r = s(rasr::Span<double>(high));
  CHECK(r.bucket == 2);
  CHECK(r.distance == Approx(0.25 * 40 + 0.25 * 20 - 0.5 * 10).epsilon(1e-15));
}

TEST_CASE("gates: head<k>, median and mean") {
  CHECK(Gate::parse("head2").head == 2);
  CHECK(Gate::parse("head12").head == 12);
  CHECK(Gate::parse("median").kind == Gate::Kind::median);
  CHECK(Gate::parse("mean").name() == "mean");
  CHECK_THROWS_WITH(Gate::parse("max"), Catch::Contains("unknown gate 'max'"));
  CHECK_THROWS_WITH(Gate::parse("headx"), Catch::Contains("unknown gate"));
  const double c[] = {1.0, 30.0, 12.0, 15.0};
  CHECK(Gate::parse("median").value(rasr::Span<double>(c)) == 13.5);
  CHECK(Gate::parse("mean").value(rasr::Span<double>(c)) == 14.5);
  CHECK(Gate::parse("head1").value(rasr::Span<double>(c)) == 30.0);
  const auto s = ConvexStacker<double>(Gate::parse("median"), {10.0, 20.0},
                                       Weights{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 0, 1}});
  CHECK(s.bucket(rasr::Span<double>(c)) == 1);  // median 13.5
}

TEST_CASE("population spread and mean follow numpy") {
  const double c[] = {1.0, 2.0, 3.0, 4.0};
  CHECK(rasr::candidate_mean(rasr::Span<double>(c)) == 2.5);
  CHECK(rasr::candidate_spread(rasr::Span<double>(c)) == std::sqrt(1.25));
  const double same[] = {7.0, 7.0, 7.0, 7.0};
  CHECK(rasr::candidate_spread(rasr::Span<double>(same)) == 0.0);
}

TEST_CASE("stacker validation rejects invalid weights and boundaries") {
  const Gate g = Gate::parse("head0");
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0, 5.0}, Weights{{1, 0}, {1, 0}, {1, 0}}),
                    Catch::Contains("strictly increasing"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0, 10.0}, Weights{{1, 0}, {1, 0}, {1, 0}}),
                    Catch::Contains("strictly increasing"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0}, Weights{{1, 0}, {1, 0}, {1, 0}}),
                    Catch::Contains("expected boundaries + 1"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0}, Weights{{1, 0}, {1}}), Catch::Contains("weights[1] has 1 values"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0}, Weights{{1, 0}, {1.5, -0.5}}),
                    Catch::Contains("weights[1][1] must be finite and >= 0"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0}, Weights{{1, 0}, {0.5, 0.4}}), Catch::Contains("weights[1] sums to"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {10.0}, Weights{{NAN, 1}, {0.5, 0.5}}),
                    Catch::Contains("weights[0][0] must be finite"));
  CHECK_THROWS_WITH(ConvexStacker<double>(g, {INFINITY}, Weights{{1, 0}, {0.5, 0.5}}), Catch::Contains("not finite"));
  CHECK_THROWS_WITH(ConvexStacker<double>(Gate::parse("head2"), {10.0}, Weights{{1, 0}, {0.5, 0.5}}),
                    Catch::Contains("gate head2 names a head beyond"));
  // Tolerances: tiny negative weights (solver round-off) and sums within 1e-8 are accepted.
  CHECK_NOTHROW(ConvexStacker<double>(g, {10.0}, Weights{{1 + 5e-13, -5e-13}, {0.5, 0.5 + 5e-9}}));
  CHECK_THROWS(ConvexStacker<double>(g, {10.0}, Weights{{1, -2e-12 + 0}, {0.5, 0.5}}));
  CHECK_THROWS(ConvexStacker<double>(g, {10.0}, Weights{{1, 0}, {0.5, 0.5 + 2e-8}}));
}

TEST_CASE("a candidate count that does not match the weights is an error") {
  const auto s = three_bucket();
  const double two[] = {1.0, 2.0};
  CHECK_THROWS_AS(s.bucket(rasr::Span<double>(two)), rasr::InvalidArgument);
}

TEST_CASE("stacker works in float too (header template)") {
  const ConvexStacker<float> s(Gate::parse("head0"), {1.0f}, {{1.0f, 0.0f}, {0.5f, 0.5f}});
  const float c[] = {2.0f, 4.0f};
  CHECK(s(rasr::Span<float>(c)).distance == 3.0f);
}

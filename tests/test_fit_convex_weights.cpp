#include <catch2/catch.hpp>

#include <cmath>

#include "rasr/fit/convex_weights.hpp"
#include "rasr/fit/synthetic.hpp"

using namespace rasr::fit;

namespace {

WeightProblem random_problem(std::uint64_t seed, std::size_t rows, const std::vector<double>& truth_w, double noise) {
  SplitMix rng(seed);
  WeightProblem p;
  p.heads = truth_w.size();
  for (std::size_t i = 0; i < rows; ++i) {
    const double d = (rng.uniform() * 2 - 1) * 130;
    double mix = 0;
    std::vector<double> c(p.heads);
    for (std::size_t m = 0; m < p.heads; ++m) {
      c[m] = d * (1 + 0.2 * (rng.uniform() - 0.5)) + 3 * rng.normal();
      mix += truth_w[m] * c[m];
    }
    p.add(c, mix + noise * rng.normal() * (1 + std::abs(d) * 0.02));
  }
  return p;
}

}  // namespace

TEST_CASE("both solvers recover known convex weights from noiseless candidates") {
  const std::vector<double> truth = {0.5, 0.0, 0.2, 0.3};
  const WeightProblem p = random_problem(3, 2000, truth, 0.0);
  const WeightFit exact = fit_weights_exact(p);
  const WeightFit slsqp = fit_weights_slsqp(p);
  REQUIRE(exact.objective == Approx(0.0).margin(1e-9));
  for (std::size_t m = 0; m < 4; ++m) {
    CHECK(exact.weights[m] == Approx(truth[m]).margin(1e-7));
    CHECK(slsqp.weights[m] == Approx(truth[m]).margin(1e-3));
  }
  double sum = 0;
  for (double w : exact.weights) {
    REQUIRE(w >= 0.0);
    sum += w;
  }
  REQUIRE(sum == Approx(1.0).epsilon(1e-12));
}

TEST_CASE("the exact solver is never worse than SLSQP on random problems") {
  SplitMix rng(99);
  for (int trial = 0; trial < 25; ++trial) {
    std::vector<double> w(3 + trial % 3);
    double s = 0;
    for (double& v : w) s += (v = rng.uniform());
    for (double& v : w) v /= s;
    const WeightProblem p = random_problem(1000 + static_cast<std::uint64_t>(trial), 200 + 40 * trial, w, 1.5);
    const WeightFit exact = fit_weights_exact(p);
    const WeightFit slsqp = fit_weights_slsqp(p);
    INFO("trial " << trial);
    REQUIRE(exact.objective <= slsqp.objective + 1e-12);
    REQUIRE(exact.objective == Approx(convex_objective(p, exact.weights)));
  }
}

TEST_CASE("the exact optimum is below every point of a simplex grid") {
  const WeightProblem p = random_problem(7, 300, {0.25, 0.25, 0.5}, 2.0);
  const WeightFit exact = fit_weights_exact(p);
  double grid_best = 1e300;
  const int steps = 60;
  for (int a = 0; a <= steps; ++a)
    for (int b = 0; a + b <= steps; ++b) {
      const std::vector<double> w = {a / double(steps), b / double(steps), (steps - a - b) / double(steps)};
      grid_best = std::min(grid_best, convex_objective(p, w));
    }
  REQUIRE(exact.objective <= grid_best + 1e-12);
}

TEST_CASE("objective is the mean relative error with the 0.5 m floor") {
  WeightProblem p;
  p.heads = 2;
  p.add({1.0, 3.0}, 2.0);   // pred 2 -> 0
  p.add({0.0, 1.0}, 0.1);   // pred 0.5 -> 0.4 / 0.5
  REQUIRE(convex_objective(p, {0.5, 0.5}) == Approx((0.0 + 0.8) / 2));
  REQUIRE_THROWS_AS(convex_objective(p, {1.0}), rasr::InvalidArgument);
  REQUIRE(parse_weight_solver("exact") == WeightSolver::exact);
  REQUIRE_THROWS_WITH(parse_weight_solver("lbfgs"), Catch::Contains("lbfgs"));
  // No rows: uniform weights.
  WeightProblem empty;
  REQUIRE(fit_weights_exact(empty).weights == std::vector<double>(4, 0.25));
}

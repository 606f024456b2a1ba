#pragma once
// Convex mixture weights for the bucketed stacker: w >= 0, sum w = 1, minimising
//   J(w) = mean_i |x_i . w - y_i| / max(|y_i|, 0.5)
// over the rows of one bucket.
//
// Two solvers:
// - fit_weights_slsqp: SLSQP through NLopt from the uniform start, as the released procedure
//   does with scipy (subgradients of a non-smooth objective, so it may stop short of the optimum).
// - fit_weights_exact: J is piecewise linear, so its minimum is a linear program. Its dual,
//     maximise z - sum_i u_i y_i  s.t.  z <= sum_i u_i x_im (each head m),  |u_i| <= a_i,
//   with a_i = 1 / max(|y_i|, 0.5), has one row per head and one boxed column per data row; GLPK's
//   dual simplex with the long-step ratio test solves it in a few bound-flipping passes, and the
//   optimal weights are the duals of the head rows.
// The solvers are compiled into rasr::fit, which links NLopt and GLPK privately.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/fit/table.hpp"

namespace rasr::fit {

// One bucket's rows: x is rows x heads (row-major), y the true distances.
struct WeightProblem {
  std::size_t heads = 4;
  std::vector<double> x;
  std::vector<double> y;

  std::size_t rows() const noexcept { return y.size(); }
  void add(Span<double> candidates, double truth) {
    x.insert(x.end(), candidates.begin(), candidates.end());
    y.push_back(truth);
  }
  void check() const {
    if (heads == 0 || x.size() != y.size() * heads) throw InvalidArgument("weight problem: x is not rows x heads");
  }
};

struct WeightFit {
  std::vector<double> weights;
  double objective = 0;   // J(weights)
  int evaluations = 0;    // objective evaluations (SLSQP) or simplex iterations (exact)
  bool converged = true;
};

inline double convex_objective(const WeightProblem& p, const double* w, double* gradient = nullptr) {
  const std::size_t n = p.rows(), h = p.heads;
  if (n == 0) return 0;
  if (gradient) std::fill(gradient, gradient + h, 0.0);
  double total = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double* xi = p.x.data() + i * h;
    double pred = xi[0] * w[0];
    for (std::size_t m = 1; m < h; ++m) pred += xi[m] * w[m];
    const double inv = 1.0 / std::max(std::abs(p.y[i]), kRelativeFloor);
    const double e = pred - p.y[i];
    total += std::abs(e) * inv;
    if (gradient && e != 0) {
      const double g = e > 0 ? inv : -inv;
      for (std::size_t m = 0; m < h; ++m) gradient[m] += g * xi[m];
    }
  }
  const double scale = 1.0 / static_cast<double>(n);
  if (gradient)
    for (std::size_t m = 0; m < h; ++m) gradient[m] *= scale;
  return total * scale;
}

inline double convex_objective(const WeightProblem& p, const std::vector<double>& w) {
  if (w.size() != p.heads) throw InvalidArgument("weights have " + std::to_string(w.size()) + " entries, expected " +
                                                 std::to_string(p.heads));
  return convex_objective(p, w.data());
}

// Clamps to >= 0 and renormalises to sum 1 (uniform when nothing is left).
inline std::vector<double> project_to_simplex_rows(std::vector<double> w) {
  double sum = 0;
  for (double& v : w) {
    if (!(v > 0)) v = 0;
    sum += v;
  }
  if (!(sum > 0) || !std::isfinite(sum)) return std::vector<double>(w.size(), 1.0 / static_cast<double>(w.size()));
  for (double& v : w) v /= sum;
  return w;
}

inline std::vector<double> uniform_weights(std::size_t heads) {
  return std::vector<double>(heads, 1.0 / static_cast<double>(heads));
}

// SLSQP (NLopt) from the uniform start, at most `max_evaluations` objective evaluations; keeps
// the best feasible point seen (converged = false when NLopt stops on roundoff). ftol_abs > 0
// stops when an iteration changes the objective by less than it (scipy's SLSQP default, the
// paper's: 1e-6); 0: rasr's tight tolerances (relative 1e-12 on f, 1e-10 on w).
WeightFit fit_weights_slsqp(const WeightProblem& p, int max_evaluations = 300, double ftol_abs = 0);

// The exact minimum via the dual LP above (GLPK). Throws rasr::Error when GLPK fails.
WeightFit fit_weights_exact(const WeightProblem& p);

enum class WeightSolver { slsqp, exact };

inline WeightSolver parse_weight_solver(const std::string& name) {
  if (name == "slsqp") return WeightSolver::slsqp;
  if (name == "exact") return WeightSolver::exact;
  throw InvalidArgument("unknown solver '" + name + "' (use slsqp or exact)");
}

inline const char* solver_name(WeightSolver s) { return s == WeightSolver::slsqp ? "slsqp" : "exact"; }

}  // namespace rasr::fit

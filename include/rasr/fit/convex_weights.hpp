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
// Link rasr::fit (NLopt::nlopt and glpk).
#include <glpk.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <nlopt.hpp>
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

inline WeightFit fit_weights_slsqp(const WeightProblem& p, int max_evaluations = 300) {
  p.check();
  WeightFit fit;
  fit.weights = uniform_weights(p.heads);
  if (p.rows() == 0) return fit;
  struct State {
    const WeightProblem* problem = nullptr;
    int evaluations = 0;
    double best = std::numeric_limits<double>::infinity();
    std::vector<double> best_w;
  } state;
  state.problem = &p;
  nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(p.heads));
  opt.set_lower_bounds(0.0);
  opt.set_upper_bounds(1.0);
  opt.set_min_objective(
      [](unsigned n, const double* w, double* grad, void* data) -> double {
        auto* s = static_cast<State*>(data);
        ++s->evaluations;
        const double value = convex_objective(*s->problem, w, grad);
        double sum = 0;
        for (unsigned m = 0; m < n; ++m) sum += w[m];
        bool feasible = std::abs(sum - 1.0) < 1e-8;
        for (unsigned m = 0; m < n; ++m) feasible = feasible && w[m] >= -1e-12;
        if (feasible && value < s->best) {
          s->best = value;
          s->best_w.assign(w, w + n);
        }
        return value;
      },
      &state);
  opt.add_equality_constraint(
      [](unsigned n, const double* w, double* grad, void*) -> double {
        double sum = -1.0;
        for (unsigned m = 0; m < n; ++m) {
          sum += w[m];
          if (grad) grad[m] = 1.0;
        }
        return sum;
      },
      nullptr, 1e-12);
  opt.set_maxeval(max_evaluations);
  opt.set_ftol_rel(1e-12);
  opt.set_xtol_rel(1e-10);
  std::vector<double> w = fit.weights;
  double value = 0;
  try {
    opt.optimize(w, value);
  } catch (const std::exception&) {
    fit.converged = false;  // roundoff-limited or failed line search: keep the best point seen
  }
  fit.evaluations = state.evaluations;
  if (!state.best_w.empty()) fit.weights = project_to_simplex_rows(state.best_w);
  fit.objective = convex_objective(p, fit.weights);
  return fit;
}

inline WeightFit fit_weights_exact(const WeightProblem& p) {
  p.check();
  WeightFit fit;
  fit.weights = uniform_weights(p.heads);
  const std::size_t n = p.rows(), h = p.heads;
  if (n == 0) return fit;
  glp_term_out(GLP_OFF);
  std::unique_ptr<glp_prob, void (*)(glp_prob*)> lp(glp_create_prob(), glp_delete_prob);
  glp_set_obj_dir(lp.get(), GLP_MAX);
  glp_add_rows(lp.get(), static_cast<int>(h));
  for (std::size_t m = 0; m < h; ++m) glp_set_row_bnds(lp.get(), static_cast<int>(m + 1), GLP_UP, 0.0, 0.0);
  glp_add_cols(lp.get(), static_cast<int>(n + 1));
  // Column 1: z (free). Columns 2..n+1: u_i in [-a_i, a_i].
  glp_set_col_bnds(lp.get(), 1, GLP_FR, 0.0, 0.0);
  glp_set_obj_coef(lp.get(), 1, 1.0);
  const std::size_t nnz = h + n * h;
  std::vector<int> ia(nnz + 1), ja(nnz + 1);
  std::vector<double> ar(nnz + 1);
  std::size_t k = 1;
  for (std::size_t m = 0; m < h; ++m, ++k) {
    ia[k] = static_cast<int>(m + 1);
    ja[k] = 1;
    ar[k] = 1.0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const int col = static_cast<int>(i + 2);
    const double a = 1.0 / std::max(std::abs(p.y[i]), kRelativeFloor);
    glp_set_col_bnds(lp.get(), col, GLP_DB, -a, a);
    glp_set_obj_coef(lp.get(), col, -p.y[i]);
    for (std::size_t m = 0; m < h; ++m, ++k) {
      ia[k] = static_cast<int>(m + 1);
      ja[k] = col;
      ar[k] = -p.x[i * h + m];
    }
  }
  glp_load_matrix(lp.get(), static_cast<int>(nnz), ia.data(), ja.data(), ar.data());
  glp_smcp params;
  glp_init_smcp(&params);
  params.msg_lev = GLP_MSG_OFF;
  params.meth = GLP_DUALP;
  params.r_test = GLP_RT_FLIP;
  glp_std_basis(lp.get());
  const int status = glp_simplex(lp.get(), &params);
  if (status != 0 || glp_get_status(lp.get()) != GLP_OPT) {
    throw Error("exact convex-weight LP failed (GLPK status " + std::to_string(status) + ", solution status " +
                std::to_string(glp_get_status(lp.get())) + ") on " + std::to_string(n) + " rows");
  }
  std::vector<double> w(h);
  for (std::size_t m = 0; m < h; ++m) w[m] = glp_get_row_dual(lp.get(), static_cast<int>(m + 1));
  fit.weights = project_to_simplex_rows(w);
  fit.evaluations = glp_get_it_cnt(lp.get());
  fit.objective = convex_objective(p, fit.weights);
  return fit;
}

enum class WeightSolver { slsqp, exact };

inline WeightSolver parse_weight_solver(const std::string& name) {
  if (name == "slsqp") return WeightSolver::slsqp;
  if (name == "exact") return WeightSolver::exact;
  throw InvalidArgument("unknown solver '" + name + "' (use slsqp or exact)");
}

inline const char* solver_name(WeightSolver s) { return s == WeightSolver::slsqp ? "slsqp" : "exact"; }

}  // namespace rasr::fit

// The convex-weight solvers: NLopt's SLSQP and the exact LP through GLPK (see convex_weights.hpp).
#include "rasr/fit/convex_weights.hpp"

#include <glpk.h>

#include <memory>
#include <nlopt.hpp>

#include "rasr/dependency_error.hpp"

namespace rasr::fit {

WeightFit fit_weights_slsqp(const WeightProblem& p, int max_evaluations, double ftol_abs) {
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
  if (ftol_abs > 0) {
    opt.set_ftol_abs(ftol_abs);
  } else {
    opt.set_ftol_rel(1e-12);
    opt.set_xtol_rel(1e-10);
  }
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

WeightFit fit_weights_exact(const WeightProblem& p) {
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
    throw DependencyError("fit::convex_weights: the exact convex-weight LP on " + std::to_string(n) +
                          " rows: GLPK (glp_simplex): status " + std::to_string(status) + ", solution status " +
                          std::to_string(glp_get_status(lp.get())));
  }
  std::vector<double> w(h);
  for (std::size_t m = 0; m < h; ++m) w[m] = glp_get_row_dual(lp.get(), static_cast<int>(m + 1));
  fit.weights = project_to_simplex_rows(w);
  fit.evaluations = glp_get_it_cnt(lp.get());
  fit.objective = convex_objective(p, fit.weights);
  return fit;
}

}  // namespace rasr::fit

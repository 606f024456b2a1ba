// The ridge sin/cos heading baseline's BLAS parts (rasr/heading/ridge.hpp).
#include <xtensor-blas/xlinalg.hpp>

#include "rasr/heading/ridge.hpp"

namespace rasr::heading {

RidgeHeadingModel fit_ridge_heading(const xt::xtensor<double, 2>& x, const xt::xtensor<double, 1>& heading_deg,
                                    std::vector<std::string> names, double alpha, std::string target_column) {
  const std::size_t n = x.shape(0), p = x.shape(1);
  if (n == 0) throw InvalidArgument("heading::fit_ridge_heading: no training rows");
  if (heading_deg.shape(0) != n) {
    throw InvalidArgument("heading::fit_ridge_heading: " + std::to_string(n) + " rows but " +
                          std::to_string(heading_deg.shape(0)) + " headings");
  }
  if (names.size() != p) {
    throw InvalidArgument("heading::fit_ridge_heading: " + std::to_string(p) + " feature columns but " +
                          std::to_string(names.size()) + " names");
  }
  if (!std::isfinite(alpha) || alpha < 0) throw InvalidArgument("heading::fit_ridge_heading: ridge alpha must be >= 0");
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(heading_deg(i))) throw InvalidArgument("heading::fit_ridge_heading: heading of row " + std::to_string(i) + " is not finite");
    for (std::size_t j = 0; j < p; ++j) {
      if (!std::isfinite(x(i, j))) {
        throw InvalidArgument("heading::fit_ridge_heading: row " + std::to_string(i) + ", feature '" + names[j] +
                              "' is not finite");
      }
    }
  }
  RidgeHeadingModel model;
  model.feature_names = std::move(names);
  model.ridge_alpha = alpha;
  model.target_column = std::move(target_column);
  model.rows = n;
  model.mean.assign(p, 0.0);
  model.stdev.assign(p, 0.0);
  for (std::size_t j = 0; j < p; ++j) {
    double s = 0;
    for (std::size_t i = 0; i < n; ++i) s += x(i, j);
    const double mu = s / static_cast<double>(n);
    double v = 0;
    for (std::size_t i = 0; i < n; ++i) v += (x(i, j) - mu) * (x(i, j) - mu);
    model.mean[j] = mu;
    model.stdev[j] = std::sqrt(v / static_cast<double>(n));
  }
  xt::xtensor<double, 2> design = xt::ones<double>({n, p + 1});
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < p; ++j) design(i, j) = (x(i, j) - model.mean[j]) / model.effective_std(j);
  }
  auto targets = xt::xtensor<double, 2>::from_shape({n, 2});
  constexpr double kRadians = 3.141592653589793238462643383279502884 / 180.0;
  for (std::size_t i = 0; i < n; ++i) {
    targets(i, 0) = std::sin(heading_deg(i) * kRadians);
    targets(i, 1) = std::cos(heading_deg(i) * kRadians);
  }
  const auto design_t = xt::transpose(design);
  xt::xtensor<double, 2> gram = xt::linalg::dot(design_t, design);
  for (std::size_t j = 0; j < p; ++j) gram(j, j) += alpha;  // the bias (last) is not penalised
  const xt::xtensor<double, 2> rhs = xt::linalg::dot(design_t, targets);
  xt::xtensor<double, 2> solution;
  try {
    solution = xt::linalg::solve(gram, rhs);
  } catch (const std::exception& e) {
    throw InvalidArgument(std::string("heading::fit_ridge_heading: the normal equations are singular (") + e.what() +
                          "); use a ridge alpha > 0");
  }
  model.sin_weights.resize(p + 1);
  model.cos_weights.resize(p + 1);
  for (std::size_t j = 0; j <= p; ++j) {
    model.sin_weights[j] = solution(j, 0);
    model.cos_weights[j] = solution(j, 1);
  }
  return model;
}

xt::xtensor<double, 1> predict_ridge_heading(const RidgeHeadingModel& model, const xt::xtensor<double, 2>& x) {
  const std::size_t n = x.shape(0), p = model.features();
  if (x.shape(1) != p) {
    throw InvalidArgument("heading::predict_ridge_heading: expected " + std::to_string(p) + " feature columns, got " +
                          std::to_string(x.shape(1)));
  }
  xt::xtensor<double, 2> design = xt::ones<double>({n, p + 1});
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < p; ++j) design(i, j) = (x(i, j) - model.mean[j]) / model.effective_std(j);
  }
  auto weights = xt::xtensor<double, 2>::from_shape({p + 1, 2});
  for (std::size_t j = 0; j <= p; ++j) {
    weights(j, 0) = model.sin_weights[j];
    weights(j, 1) = model.cos_weights[j];
  }
  const xt::xtensor<double, 2> sc = xt::linalg::dot(design, weights);
  auto out = xt::xtensor<double, 1>::from_shape({n});
  constexpr double kDegrees = 180.0 / 3.141592653589793238462643383279502884;
  for (std::size_t i = 0; i < n; ++i) out(i) = wrap360(std::atan2(sc(i, 0), sc(i, 1)) * kDegrees + 360.0);
  return out;
}

}  // namespace rasr::heading

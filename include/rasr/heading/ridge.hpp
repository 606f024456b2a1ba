#pragma once
// The ridge sin/cos heading baseline's compiled parts, in rasr::heading (the only BLAS/LAPACK
// user; xtensor-blas stays private): the fit and the batch prediction of the model that
// rasr/heading_estimators.hpp holds with its per-row prediction. Its JSON file: io/config.hpp.
//
//   auto model = rasr::heading::fit_ridge_heading(x, heading_deg, names);  // x: rows x features
//   xt::xtensor<double, 1> phi = rasr::heading::predict_ridge_heading(model, x);  // [0, 360)
#include <string>
#include <vector>

#include <xtensor/xtensor.hpp>

#include "rasr/heading_estimators.hpp"

namespace rasr::heading {

// Fits on raw (unstandardised) rows x features and headings in degrees: mean and population
// std per feature, then ridge (alpha on the weights, not on the bias) for sin and cos, solved
// from the normal equations. Throws rasr::InvalidArgument on mismatched sizes, no rows or
// non-finite values.
RidgeHeadingModel fit_ridge_heading(const xt::xtensor<double, 2>& x, const xt::xtensor<double, 1>& heading_deg,
                                    std::vector<std::string> names, double alpha = 1e-2,
                                    std::string target_column = "heading_num");

// Headings in degrees, [0, 360), for rows x features at once (BLAS); equal to
// RidgeHeadingModel::predict row by row.
xt::xtensor<double, 1> predict_ridge_heading(const RidgeHeadingModel& model, const xt::xtensor<double, 2>& x);

}  // namespace rasr::heading

#pragma once
// The public from-scratch heading baseline of the RASR release: ridge regression of sin and cos of
// the heading on the standardised pair descriptor, stored in the release's JSON format
// (model_type "public_heading_ridge_sincos"). The model and its per-row prediction are here; its
// fit and batch prediction use BLAS and are compiled into rasr::heading (rasr/heading/ridge.hpp),
// its JSON file is read and written by rasr::io (io/config.hpp).
//
//   auto model = rasr::heading::fit_ridge_heading(x, heading_deg, names);  // heading/ridge.hpp
//   double phi = model.predict(descriptor_values);                        // [0, 360)
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/heading.hpp"
#include "rasr/span.hpp"

RASR_EXACT_BEGIN

namespace rasr::heading {

class RidgeHeadingModel {
 public:
  static constexpr const char* kModelType = "public_heading_ridge_sincos";
  // Standard deviations below this count as 1, as the release does.
  static constexpr double kMinStd = 1e-8;

  std::vector<std::string> feature_names;
  std::vector<double> mean, stdev;  // JSON keys "mean" and "std"
  std::vector<double> sin_weights, cos_weights;  // features + 1 values each, the bias last
  double ridge_alpha = 1e-2;
  std::string target_column = "heading_num";
  std::size_t rows = 0;  // training rows
  std::string metadata_json;  // the file's other keys, as one JSON object's text (empty: none), kept on save

  std::size_t features() const noexcept { return feature_names.size(); }

  double effective_std(std::size_t j) const noexcept { return stdev[j] < kMinStd ? 1.0 : stdev[j]; }

  // Predicted sin and cos for one row ordered as feature_names.
  void predict_sincos(Span<double> row, double& sin_out, double& cos_out) const {
    if (row.size() != features()) {
      throw InvalidArgument("heading::RidgeHeadingModel::predict: expected " + std::to_string(features()) + " features, got " +
                            std::to_string(row.size()));
    }
    const std::size_t p = features();
    double s = 0, c = 0;
    for (std::size_t j = 0; j < p; ++j) {
      const double z = (row[j] - mean[j]) / effective_std(j);
      s += z * sin_weights[j];
      c += z * cos_weights[j];
    }
    sin_out = s + sin_weights[p];
    cos_out = c + cos_weights[p];
  }

  // Heading in degrees, [0, 360): atan2 of the predicted sin and cos.
  double predict(Span<double> row) const {
    double s = 0, c = 0;
    predict_sincos(row, s, c);
    constexpr double kDegrees = 180.0 / 3.141592653589793238462643383279502884;
    return wrap360(std::atan2(s, c) * kDegrees + 360.0);
  }

  // Sizes agree, all values finite. `where` names the file in the message.
  void validate(const std::string& where) const {
    const std::size_t p = features();
    if (p == 0) throw ConfigError(where + ": feature_names is empty");
    auto check = [&](const std::vector<double>& v, const char* key, std::size_t expected) {
      if (v.size() != expected) {
        throw ConfigError(where + ": " + key + " has " + std::to_string(v.size()) + " values, expected " +
                          std::to_string(expected) + (expected == p + 1 ? " (features + bias)" : " (one per feature)"));
      }
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (!std::isfinite(v[i])) throw ConfigError(where + ": " + key + "[" + std::to_string(i) + "] is not finite");
      }
    };
    check(mean, "mean", p);
    check(stdev, "std", p);
    check(sin_weights, "sin_weights", p + 1);
    check(cos_weights, "cos_weights", p + 1);
  }
};

}  // namespace rasr::heading

RASR_EXACT_END

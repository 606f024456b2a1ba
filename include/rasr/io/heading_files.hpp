#pragma once
// Deprecated: this header moved to rasr/heading/files.hpp, and its names from rasr::io to
// rasr::heading (the component that compiles them). This forward and the names below stay for
// one release so that embedding code keeps building; include the new path.
// A note, not a warning (a -Werror build keeps building); renamed names carry [[deprecated]].
#pragma message("rasr/io/heading_files.hpp is deprecated: include rasr/heading/files.hpp (namespace rasr::heading)")
#include "rasr/heading/files.hpp"

namespace rasr::io {
using HeadingFeatures [[deprecated("use rasr::heading::HeadingFeatures (rasr/heading/files.hpp)")]] = heading::HeadingFeatures;
using HeadingReadOptions [[deprecated("use rasr::heading::HeadingReadOptions (rasr/heading/files.hpp)")]] =
    heading::HeadingReadOptions;
using NonFinite [[deprecated("use rasr::heading::NonFinite (rasr/heading/files.hpp)")]] = heading::NonFinite;
using RidgePredictReport [[deprecated("use rasr::heading::RidgePredictReport (rasr/heading/files.hpp)")]] =
    heading::RidgePredictReport;

[[deprecated("use rasr::heading::parse_non_finite (rasr/heading/files.hpp)")]] inline heading::NonFinite
parse_non_finite(const std::string& text) {
  return heading::parse_non_finite(text);
}

[[deprecated("use rasr::heading::read_heading_features (rasr/heading/files.hpp)")]] inline heading::HeadingFeatures
read_heading_features(const std::filesystem::path& path, const heading::HeadingReadOptions& options) {
  return heading::read_heading_features(path, options);
}

[[deprecated("use rasr::heading::predict_ridge_headings (rasr/heading/files.hpp)")]] inline heading::RidgePredictReport
predict_ridge_headings(const heading::RidgeHeadingModel& model, const std::filesystem::path& features,
                       const std::filesystem::path& out, heading::NonFinite non_finite = heading::NonFinite::skip,
                       std::size_t limit = 0, bool progress = true, const LogSink& log = {}) {
  return heading::predict_ridge_headings(model, features, out, non_finite, limit, progress, log);
}
}  // namespace rasr::io

#pragma once
// Deprecated: this header moved to rasr/heading/files.hpp, and its names from rasr::io to
// rasr::heading (the component that compiles them). This forward and the names below stay for
// one release so that embedding code keeps building; include the new path.
#if defined(__GNUC__) || defined(__clang__)
#warning "rasr/io/heading_files.hpp is deprecated: include rasr/heading/files.hpp (namespace rasr::heading)"
#endif
#include "rasr/heading/files.hpp"

namespace rasr::io {
using heading::HeadingFeatures;
using heading::HeadingReadOptions;
using heading::NonFinite;
using heading::parse_non_finite;
using heading::predict_ridge_headings;
using heading::read_heading_features;
using heading::RidgePredictReport;
}  // namespace rasr::io

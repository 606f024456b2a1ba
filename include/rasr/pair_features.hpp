#pragma once
// One ordered pair's features from its symmetric backbone outputs: the 422-value descriptor
// and, when asked, the geometric heading with its distance (distance_geo). rasr::Navigator and
// the split extraction (rasr::pipeline::extract: rasr-extract, rasr-pairuav) both compute a
// pair's features here, so the runtime and the files it is checked against cannot drift apart.
//
//   rasr::PairFeatureOptions options;
//   options.geometric = rasr::heading::GeometricOptions{};   // also the geometric heading
//   rasr::descriptor::Workspace workspace;                    // reused across pairs
//   const rasr::PairFeatures f = rasr::pair_features(outputs, options, workspace);
//   // f.descriptor (422 values); f.geometric->heading_deg, f.geometric->distance_geo
//
// `outputs` is any value with the backbone's six arrays as members (batch 0 = a->b, 1 = b->a):
// pred1_pts3d, pred2_pts3d_in_other_view (2, H, W, 3), pred1_conf, pred2_conf (2, H, W) and
// pred1_desc, pred2_desc ((B, H, W, D), batch 0 read; empty: NaN descriptor columns), e.g.
// rasr::backbone::PairOutputs or a rasr-backbone --out read back (rasr/io/point_map_dump.hpp).
#include <chrono>
#include <exception>
#include <optional>
#include <string>

#include "rasr/clock.hpp"
#include "rasr/descriptor.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/heading_estimators.hpp"

RASR_EXACT_BEGIN

namespace rasr {

struct PairFeatureOptions {
  descriptor::Options descriptor;                      // the descriptor's threads
  std::optional<heading::GeometricOptions> geometric;  // set: also the geometric heading
};

struct PairFeatures {
  descriptor::Descriptor descriptor{};
  // With options.geometric: the fit, or why there is none (too few usable points). A failed fit
  // does not fail the pair's descriptor: the split job keeps the row and writes heading "nan".
  std::optional<heading::GeometricHeading> geometric;
  std::exception_ptr geometric_error;
  double descriptor_seconds = 0, geometric_seconds = 0;  // wall time of each part

  // The failed fit's message; empty when there is none.
  std::string geometric_failure() const {
    if (!geometric_error) return {};
    try {
      std::rethrow_exception(geometric_error);
    } catch (const std::exception& e) {
      return e.what();
    }
  }
};

// Throws what descriptor::compute throws (rasr::InvalidArgument for misshapen maps); a failed
// geometric fit (a rasr::Error) is kept in geometric_error instead.
template <class Outputs>
PairFeatures pair_features(const Outputs& outputs, const PairFeatureOptions& options, descriptor::Workspace& workspace) {
  PairFeatures f;
  auto t0 = Clock::now();
  f.descriptor = descriptor::compute(
      descriptor::pair_maps(outputs.pred1_pts3d, outputs.pred2_pts3d_in_other_view, outputs.pred1_conf,
                            outputs.pred2_conf, outputs.pred1_desc, outputs.pred2_desc),
      options.descriptor, workspace);
  f.descriptor_seconds = seconds_since(t0);
  if (options.geometric) {
    t0 = Clock::now();
    try {
      f.geometric = heading::geometric_heading(outputs.pred1_pts3d, outputs.pred2_pts3d_in_other_view,
                                               outputs.pred1_conf, outputs.pred2_conf, *options.geometric);
    } catch (const Error&) {
      f.geometric_error = std::current_exception();
    }
    f.geometric_seconds = seconds_since(t0);
  }
  return f;
}

}  // namespace rasr

RASR_EXACT_END

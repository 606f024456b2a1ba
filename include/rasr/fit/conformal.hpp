#pragma once
// Calibrated intervals of the command (rasr/intervals.hpp) by split conformal prediction, and
// their coverage measured on scored rows. Compiled in rasr::fit (src/fit/conformal.cpp).
//
// Procedure (rasr-fit --coverage C): the fit rows' scenes are split (seeded, scene-disjoint)
// into a proper part and a conformal part (conformal_fraction of the scenes). The calibration
// is fitted on the proper part alone; on each conformal row it gives the continuous estimate,
// whose signed errors e_d = range - distance_continuous_m and e_h = wrap180(heading -
// heading_continuous_deg) are grouped by the row's regime (bucket x sign x spread segment).
// From n errors of a group, with a = 1 - C, the bounds are the k_lo-th and k_hi-th smallest,
// k_lo = floor((n + 1) a / 2) and k_hi = ceil((n + 1)(1 - a / 2)): under exchangeability each
// tail holds at most a / 2 of new rows, so the interval covers at least C. Pooling rule: a
// regime with fewer than min_rows conformal rows (and at least ceil(2 / a) - 1, which k_lo >= 1
// needs, whatever min_rows says) gets no bounds of its own and uses its bucket's, pooled over
// all its regimes; a bucket below that uses the global bounds. The written calibration is the
// one fitted on all fit rows (so commands equal a run without intervals); its intervals are
// those of the proper-part fit, which the report's coverage on held-out scenes checks.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "rasr/calibration.hpp"
#include "rasr/fit/pipeline.hpp"
#include "rasr/fit/table.hpp"
#include "rasr/intervals.hpp"

namespace rasr::fit {

struct ConformalOptions {
  double coverage = 0.9;            // nominal, in (0, 1)
  double conformal_fraction = 0.25;  // share of the fit rows' scenes held for the scores
  std::size_t min_rows = 50;        // fewer conformal rows: pooled with the bucket (see above)
  std::uint64_t seed = 0;           // of the proper / conformal scene split
};

// The (lower, upper) split-conformal bounds of `errors` at `coverage` (the order statistics
// above). Throws rasr::InvalidArgument when there are too few errors for them.
Interval conformal_bounds(std::vector<double> errors, double coverage);

// Bounds per regime from the errors of `calibration` (without intervals) on `rows`.
CommandIntervals fit_intervals(const Calibration& calibration, const LabelledTable& rows, double coverage,
                               std::size_t min_rows);

// The whole procedure above on the fit rows; `options` the fit's own (the proper-part fit skips
// the baselines, the second solver and the decoder, which the bounds do not read). Throws
// rasr::InvalidArgument for fewer than two scenes or too few conformal rows (run_fit then
// writes no intervals and logs why).
CommandIntervals conformal_intervals(const LabelledTable& fit_rows, const FitOptions& options,
                                     const ConformalOptions& conformal);

// Coverage of the intervals of `calibration` (with intervals) on `rows` (self-pairs left out).
struct CoverageStats {
  std::size_t rows = 0;
  double distance_coverage = 0, heading_coverage = 0;  // share of rows whose truth is inside
  double distance_width = 0, heading_width = 0;        // mean interval width (m, degrees)
};
struct CoverageReport {
  double nominal = 0;
  CoverageStats overall;
  std::vector<CoverageStats> buckets;  // per stacker bucket
  std::vector<std::size_t> levels = std::vector<std::size_t>(3, 0);  // rows per BoundsLevel
};
CoverageReport measure_coverage(const Calibration& calibration, const LabelledTable& rows);

nlohmann::json to_json(const CoverageReport& report, const CommandIntervals& intervals);
// The report.md section: overall and per-bucket coverage and widths, the pooling.
std::string coverage_markdown(const CoverageReport& report, const CommandIntervals& intervals,
                              const std::string& scored_set);

}  // namespace rasr::fit

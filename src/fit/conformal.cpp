#include "rasr/fit/conformal.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "rasr/error.hpp"
#include "rasr/fit/split.hpp"
#include "rasr/heading.hpp"

namespace rasr::fit {
using nlohmann::json;

namespace {

// The ranks are integers for round coverages (0.9: (n + 1) / 20), which 1 - 0.9 misses by an
// ulp; this slack keeps floor and ceil on the intended side.
constexpr double kRankSlack = 1e-9;

// Fewest errors for which both order statistics exist: k_lo >= 1 needs (n + 1) a / 2 >= 1.
std::size_t fewest_rows(double coverage) {
  return static_cast<std::size_t>(std::ceil(2.0 / (1.0 - coverage) - kRankSlack)) - 1;
}

void require_coverage(double coverage) {
  if (!(coverage > 0.0 && coverage < 1.0)) {
    throw InvalidArgument(fmt::format("fit::conformal_bounds: coverage must be in (0, 1), got {}", coverage));
  }
}

struct RowErrors {
  std::vector<double> distance, heading;
  void add(double d, double h) {
    distance.push_back(d);
    heading.push_back(h);
  }
};

ErrorBounds bounds_of(const RowErrors& e, double coverage) {
  ErrorBounds b;
  b.distance_m = conformal_bounds(e.distance, coverage);
  b.heading_deg = conformal_bounds(e.heading, coverage);
  b.rows = e.distance.size();
  return b;
}

// The truth's error is inside [lo, hi] (heading: modulo 360).
bool covers_heading(const Interval& offsets, double error) {
  return offsets.contains(error) || offsets.contains(error + 360.0) || offsets.contains(error - 360.0);
}

}  // namespace

Interval conformal_bounds(std::vector<double> errors, double coverage) {
  require_coverage(coverage);
  const std::size_t n = errors.size();
  const double alpha = 1.0 - coverage;
  const double lo_rank = std::floor((static_cast<double>(n) + 1.0) * alpha / 2.0 + kRankSlack);
  const double hi_rank = std::ceil((static_cast<double>(n) + 1.0) * (1.0 - alpha / 2.0) - kRankSlack);
  if (lo_rank < 1.0 || hi_rank > static_cast<double>(n)) {
    throw InvalidArgument(fmt::format("fit::conformal_bounds: {} errors are too few for coverage {} (need {})", n,
                                      coverage, fewest_rows(coverage)));
  }
  std::sort(errors.begin(), errors.end());
  return {errors[static_cast<std::size_t>(lo_rank) - 1], errors[static_cast<std::size_t>(hi_rank) - 1]};
}

CommandIntervals fit_intervals(const Calibration& calibration, const LabelledTable& rows, double coverage,
                               std::size_t min_rows) {
  require_coverage(coverage);
  const std::size_t floor_rows = std::max(min_rows, fewest_rows(coverage));
  const std::size_t buckets = calibration.stacker().buckets();
  using Key = std::tuple<std::size_t, bool, long long>;  // bucket, sign, segment (-1: none)
  std::map<Key, RowErrors> by_regime;
  std::vector<RowErrors> by_bucket(buckets);
  RowErrors all;
  for (std::size_t i = 0; i < rows.rows(); ++i) {
    if (rows.is_self_pair(i)) continue;
    Calibration::Trace t;
    const Command c = calibration.command(rows.row_candidates(i), rows.heading_pred[i], &t);
    const double ed = rows.range[i] - c.distance_continuous_m;
    const double eh = wrap180(rows.heading[i] - c.heading_continuous_deg);
    const Key key{t.regime.bucket, t.regime.positive,
                  t.regime.segment ? static_cast<long long>(*t.regime.segment) : -1LL};
    by_regime[key].add(ed, eh);
    by_bucket[t.regime.bucket].add(ed, eh);
    all.add(ed, eh);
  }
  if (all.distance.size() < fewest_rows(coverage)) {
    throw InvalidArgument(fmt::format("fit::fit_intervals: {} conformal rows are too few for coverage {} (need {})",
                                      all.distance.size(), coverage, fewest_rows(coverage)));
  }
  CommandIntervals out;
  out.coverage = coverage;
  out.min_rows = floor_rows;
  out.global = bounds_of(all, coverage);
  out.buckets.assign(buckets, std::nullopt);
  for (std::size_t b = 0; b < buckets; ++b) {
    if (by_bucket[b].distance.size() >= floor_rows) out.buckets[b] = bounds_of(by_bucket[b], coverage);
  }
  for (const auto& [key, errors] : by_regime) {
    if (errors.distance.size() < floor_rows) continue;
    RegimeBounds r;
    r.bucket = std::get<0>(key);
    r.positive = std::get<1>(key);
    if (std::get<2>(key) >= 0) r.segment = static_cast<std::size_t>(std::get<2>(key));
    r.bounds = bounds_of(errors, coverage);
    out.regimes.push_back(r);
  }
  return out;
}

CommandIntervals conformal_intervals(const LabelledTable& fit_rows, const FitOptions& options,
                                     const ConformalOptions& conformal) {
  require_coverage(conformal.coverage);
  SceneSplit split;
  try {
    split = split_by_scene(fit_rows.scene, conformal.conformal_fraction, conformal.seed);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(std::string("fit::conformal_intervals: ") + e.what());
  }
  FitOptions proper_options = options;
  proper_options.fit_baselines = false;
  proper_options.compare_solvers = false;
  proper_options.fit_decoder = false;
  const FitResult proper = fit_calibration(fit_rows.subset(split.first), proper_options);
  return fit_intervals(proper.calibration(), fit_rows.subset(split.second), conformal.coverage, conformal.min_rows);
}

CoverageReport measure_coverage(const Calibration& calibration, const LabelledTable& rows) {
  if (!calibration.intervals()) throw InvalidArgument("fit::measure_coverage: the calibration has no intervals");
  const CommandIntervals& intervals = *calibration.intervals();
  CoverageReport out;
  out.nominal = intervals.coverage;
  std::vector<CoverageStats> buckets(calibration.stacker().buckets());
  auto add = [](CoverageStats& s, bool d, bool h, double wd, double wh) {
    ++s.rows;
    s.distance_coverage += d;
    s.heading_coverage += h;
    s.distance_width += wd;
    s.heading_width += wh;
  };
  for (std::size_t i = 0; i < rows.rows(); ++i) {
    if (rows.is_self_pair(i)) continue;
    Calibration::Trace t;
    const Command c = calibration.command(rows.row_candidates(i), rows.heading_pred[i], &t);
    BoundsLevel level = BoundsLevel::global;
    const ErrorBounds& b = intervals.lookup(t.regime.bucket, t.regime.positive, t.regime.segment, &level);
    ++out.levels[static_cast<std::size_t>(level)];
    const bool d = c.distance_interval_m->contains(rows.range[i]);
    const bool h = covers_heading(b.heading_deg, wrap180(rows.heading[i] - c.heading_continuous_deg));
    add(out.overall, d, h, c.distance_interval_m->width(), c.heading_interval_deg->width());
    add(buckets[t.regime.bucket], d, h, c.distance_interval_m->width(), c.heading_interval_deg->width());
  }
  for (CoverageStats* s : [&] {
         std::vector<CoverageStats*> all{&out.overall};
         for (auto& b : buckets) all.push_back(&b);
         return all;
       }()) {
    if (s->rows == 0) continue;
    const double n = static_cast<double>(s->rows);
    s->distance_coverage /= n;
    s->heading_coverage /= n;
    s->distance_width /= n;
    s->heading_width /= n;
  }
  out.buckets = std::move(buckets);
  return out;
}

namespace {
json stats_json(const CoverageStats& s) {
  return {{"rows", s.rows},
          {"distance_coverage", s.distance_coverage},
          {"heading_coverage", s.heading_coverage},
          {"distance_mean_width_m", s.distance_width},
          {"heading_mean_width_deg", s.heading_width}};
}
}  // namespace

json to_json(const CoverageReport& r, const CommandIntervals& intervals) {
  json buckets = json::array();
  for (std::size_t b = 0; b < r.buckets.size(); ++b) {
    json e = stats_json(r.buckets[b]);
    e["bucket"] = b;
    e["own_bounds"] = b < intervals.buckets.size() && intervals.buckets[b].has_value();
    buckets.push_back(e);
  }
  return {{"method", "split_conformal"},
          {"nominal_coverage", r.nominal},
          {"min_rows", intervals.min_rows},
          {"conformal_rows", intervals.global.rows},
          {"regimes_with_own_bounds", intervals.regimes.size()},
          {"overall", stats_json(r.overall)},
          {"buckets", buckets},
          {"rows_by_bounds_level",
           {{"regime", r.levels[0]}, {"bucket", r.levels[1]}, {"global", r.levels[2]}}}};
}

std::string coverage_markdown(const CoverageReport& r, const CommandIntervals& intervals,
                              const std::string& scored_set) {
  std::string md = "\n## Calibrated intervals (split conformal)\n\n";
  md += fmt::format(
      "Nominal coverage {:.3f}; bounds from {} conformal rows (a scene-disjoint part of the fit rows, scored by a "
      "calibration fitted on the rest); {} regimes have their own bounds, the others use their bucket's (fewer than "
      "{} conformal rows) or the global ones. Coverage measured on the {} rows ({}), each interval around the "
      "continuous estimate.\n\n",
      r.nominal, intervals.global.rows, intervals.regimes.size(), intervals.min_rows, r.overall.rows, scored_set);
  md += "| set | rows | distance coverage | heading coverage | mean distance width (m) | mean heading width (deg) |\n";
  md += "|---|---:|---:|---:|---:|---:|\n";
  auto row = [&](const std::string& name, const CoverageStats& s) {
    md += fmt::format("| {} | {} | {:.4f} | {:.4f} | {:.3f} | {:.2f} |\n", name, s.rows, s.distance_coverage,
                      s.heading_coverage, s.distance_width, s.heading_width);
  };
  row("all", r.overall);
  for (std::size_t b = 0; b < r.buckets.size(); ++b) {
    if (r.buckets[b].rows) row(fmt::format("bucket {}", b), r.buckets[b]);
  }
  md += fmt::format("\nRows by the bounds they used: regime {}, bucket {}, global {}.\n", r.levels[0], r.levels[1],
                    r.levels[2]);
  return md;
}

}  // namespace rasr::fit

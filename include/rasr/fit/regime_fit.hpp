#pragma once
// Fitting the regime calibrator: per (bucket, sign of r) cell the snapped affine rule with the
// lowest mean relative error, and per cell std cuts at quantiles of the candidates' spread with
// one rule per spread segment. A cell, bucket or segment with fewer than the minimum rows takes
// its parent's rule (segment -> cell -> bucket -> all rows), so no rule is fitted on a handful
// of pairs.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "rasr/calibrator.hpp"
#include "rasr/error.hpp"
#include "rasr/fit/bias_sweep.hpp"
#include "rasr/fit/cut_points.hpp"

namespace rasr::fit {

struct RegimeFitOptions {
  AffineFitOptions affine;
  std::size_t segments = 3;         // spread segments per cell (1: no segmentation)
  std::size_t min_cell_rows = 200;  // below: the cell uses its bucket's rule
  std::size_t min_segment_rows = 200;
};

// Per fitted rule: where it applies, how many rows it saw and its objective, or its fallback.
struct RegimeFitEntry {
  std::string regime;  // "all", "3", "3_pos", "3_pos_seg1"
  std::size_t rows = 0;
  double objective = 0;
  AffineSnap<double> rule;
  std::string fallback;  // empty when fitted on its own rows, else the parent it copied
};

struct RegimeRows {
  std::vector<std::size_t> bucket;
  std::vector<double> stacked;  // r
  std::vector<double> spread;   // population std of the candidates
  std::vector<double> truth;    // true distance
  std::size_t rows() const noexcept { return truth.size(); }
};

inline RegimeCalibrator<double> fit_regimes(std::size_t buckets, const RegimeRows& rows,
                                            const RegimeFitOptions& options = {},
                                            std::vector<RegimeFitEntry>* report = nullptr) {
  const std::size_t n = rows.rows();
  if (rows.bucket.size() != n || rows.stacked.size() != n || rows.spread.size() != n) {
    throw InvalidArgument("fit_regimes: columns differ in size");
  }
  if (buckets == 0) throw InvalidArgument("fit_regimes: no buckets");
  if (options.segments == 0) throw InvalidArgument("fit_regimes: segments must be >= 1");
  auto fit_on = [&](const std::vector<std::size_t>& idx) {
    std::vector<double> r(idx.size()), d(idx.size());
    for (std::size_t j = 0; j < idx.size(); ++j) {
      r[j] = rows.stacked[idx[j]];
      d[j] = rows.truth[idx[j]];
    }
    return fit_affine_snap(r, d, options.affine);
  };
  auto record = [&](std::string regime, std::size_t count, const AffineFit& fit, std::string fallback) {
    if (report) report->push_back({std::move(regime), count, fit.objective, fit.rule, std::move(fallback)});
  };

  std::vector<std::size_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = i;
  const AffineFit global = fit_on(all);
  record("all", n, global, "");

  std::vector<std::vector<std::size_t>> by_bucket(buckets);
  std::vector<std::array<std::vector<std::size_t>, 2>> by_cell(buckets);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t b = rows.bucket[i];
    if (b >= buckets) throw InvalidArgument("fit_regimes: row " + std::to_string(i) + " has bucket " + std::to_string(b));
    by_bucket[b].push_back(i);
    by_cell[b][rows.stacked[i] >= 0 ? 0 : 1].push_back(i);
  }

  typename RegimeCalibrator<double>::Cells cells(buckets);
  for (std::size_t b = 0; b < buckets; ++b) {
    const std::string bname = std::to_string(b);
    AffineFit bucket_fit = global;
    if (by_bucket[b].size() >= options.min_cell_rows) {
      bucket_fit = fit_on(by_bucket[b]);
      record(bname, by_bucket[b].size(), bucket_fit, "");
    } else {
      record(bname, by_bucket[b].size(), bucket_fit, "all");
    }
    for (int s = 0; s < 2; ++s) {
      const std::string cname = bname + (s == 0 ? "_pos" : "_neg");
      const auto& idx = by_cell[b][s];
      auto& cell = cells[b][s];
      if (idx.size() < options.min_cell_rows) {
        cell.params = bucket_fit.rule;
        record(cname, idx.size(), bucket_fit, bname);
        continue;
      }
      const AffineFit cell_fit = fit_on(idx);
      cell.params = cell_fit.rule;
      record(cname, idx.size(), cell_fit, "");
      if (options.segments < 2) continue;
      std::vector<double> spreads(idx.size());
      for (std::size_t j = 0; j < idx.size(); ++j) spreads[j] = rows.spread[idx[j]];
      SpreadSegments<double> segments;
      segments.std_cuts = quantile_cuts(spreads, options.segments, false);
      std::vector<std::vector<std::size_t>> by_segment(segments.std_cuts.size() + 1);
      for (std::size_t i : idx) by_segment[segments.segment_of(rows.spread[i])].push_back(i);
      for (std::size_t g = 0; g < by_segment.size(); ++g) {
        const std::string gname = cname + "_seg" + std::to_string(g);
        if (by_segment[g].size() < options.min_segment_rows) {
          segments.params.push_back(cell_fit.rule);
          record(gname, by_segment[g].size(), cell_fit, cname);
        } else {
          const AffineFit seg_fit = fit_on(by_segment[g]);
          segments.params.push_back(seg_fit.rule);
          record(gname, by_segment[g].size(), seg_fit, "");
        }
      }
      cell.segments = std::move(segments);
    }
  }
  return RegimeCalibrator<double>(std::move(cells));
}

}  // namespace rasr::fit

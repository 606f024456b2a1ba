#pragma once
// Cut points from calibration-set quantiles: the stacker's range-proxy boundaries (quantiles of
// |gate|) and the regime calibrator's spread cuts (quantiles of the candidates' std).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <string>
#include <vector>

#include "rasr/error.hpp"

namespace rasr::fit {

// The q-quantile (q in [0, 1]) of sorted values with numpy's default linear interpolation.
inline double quantile_sorted(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) throw InvalidArgument("quantile of an empty set");
  if (!(q >= 0.0 && q <= 1.0)) throw InvalidArgument("quantile level must be in [0, 1]");
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * frac;
}

// The quantiles at levels 1/parts, 2/parts, ..., (parts-1)/parts of `values` (non-finite values
// ignored). With `strictly_increasing`, repeated cut values (ties in the data) are dropped, so
// fewer than parts-1 cuts can come back.
inline std::vector<double> quantile_cuts(std::vector<double> values, std::size_t parts, bool strictly_increasing) {
  if (parts < 1) throw InvalidArgument("quantile_cuts: parts must be >= 1");
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  if (values.empty()) throw InvalidArgument("quantile_cuts: no finite values");
  std::sort(values.begin(), values.end());
  std::vector<double> cuts;
  for (std::size_t j = 1; j < parts; ++j) {
    const double c = quantile_sorted(values, static_cast<double>(j) / static_cast<double>(parts));
    if (strictly_increasing && !cuts.empty() && !(c > cuts.back())) continue;
    cuts.push_back(c);
  }
  return cuts;
}

// Stacker boundaries: `buckets - 1` quantile cuts of |proxy|, strictly increasing.
inline std::vector<double> range_cut_points(const std::vector<double>& proxy, std::size_t buckets) {
  std::vector<double> magnitude(proxy.size());
  std::transform(proxy.begin(), proxy.end(), magnitude.begin(), [](double v) { return std::abs(v); });
  return quantile_cuts(std::move(magnitude), buckets, true);
}

// Checks explicitly given boundaries (finite, strictly increasing); `what` names them in errors.
inline void check_cut_points(const std::vector<double>& cuts, const std::string& what) {
  for (std::size_t i = 0; i < cuts.size(); ++i) {
    if (!std::isfinite(cuts[i])) throw InvalidArgument(what + "[" + std::to_string(i) + "] is not finite");
    if (i > 0 && !(cuts[i] > cuts[i - 1])) {
      throw InvalidArgument(what + " must be strictly increasing: [" + std::to_string(i) + "] = " +
                            std::to_string(cuts[i]) + " after " + std::to_string(cuts[i - 1]));
    }
  }
}

// The six cut points the paper states (metres): --cut-points paper.
inline std::vector<double> paper_cut_points() { return {5.6, 14.2, 33.7, 53.8, 77.4, 114.8}; }

// Cut points from text: "paper" (paper_cut_points), "quantile" (none: quantiles of the
// calibration rows) or comma-separated increasing values. Throws InvalidArgument naming `what`.
inline std::vector<double> parse_cut_points(const std::string& text, const std::string& what) {
  if (text == "paper") return paper_cut_points();
  if (text == "quantile" || text.empty()) return {};
  std::vector<double> cuts;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, end - start);
    char* stop = nullptr;
    const double v = std::strtod(item.c_str(), &stop);
    if (item.empty() || stop != item.c_str() + item.size() || !std::isfinite(v)) {
      throw InvalidArgument(what + ": \"" + item + "\" is not a number (use paper, quantile or values like 5.6,14.2)");
    }
    cuts.push_back(v);
    start = end + 1;
  }
  check_cut_points(cuts, what);
  return cuts;
}

}  // namespace rasr::fit

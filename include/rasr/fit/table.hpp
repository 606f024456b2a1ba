#pragma once
// A labelled calibration table held column-wise: per row a scene, the true signed distance and
// heading, the distance candidates of the heads and the frozen heading estimate. Plus the
// challenge metrics shared with rasr-eval.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rasr/error.hpp"
#include "rasr/heading.hpp"
#include "rasr/span.hpp"

namespace rasr::fit {

// The released head order and CSV column names.
inline const std::vector<std::string>& default_head_names() {
  static const std::vector<std::string> names = {"distance_head_a", "distance_head_b", "distance_head_c",
                                                 "distance_head_d"};
  return names;
}

// Denominator floor of the relative errors.
constexpr double kRelativeFloor = 0.5;

// |estimate - truth| / max(|truth|, 0.5): one row of distance_rel_error.
inline double relative_distance_error(double estimate, double truth) noexcept {
  return std::abs(estimate - truth) / std::max(std::abs(truth), kRelativeFloor);
}

// |wrap180(estimate - truth)| / max(|truth|, 0.5): one row of angle_rel_error.
inline double relative_angle_error(double estimate, double truth) noexcept {
  return std::abs(wrap180(estimate - truth)) / std::max(std::abs(truth), kRelativeFloor);
}

struct LabelledTable {
  std::size_t heads = 4;
  std::vector<std::string> head_names = default_head_names();
  std::vector<std::string> scene_names;   // distinct scenes, by first appearance
  std::vector<std::uint32_t> scene;       // per row: index into scene_names
  std::vector<double> range;              // true signed distance (m)
  std::vector<double> heading;            // true heading (deg)
  std::vector<double> heading_pred;       // frozen heading estimate (deg)
  std::vector<double> candidates;         // rows x heads, row-major
  // Optional columns (empty when the table has none): the geometric distance of the pose fit
  // (distance_geo, rasr/heading_estimators.hpp), and which rows are self-pairs (image_a ==
  // image_b: the runtime answers (0, 0) there, and so does every scored method).
  std::vector<double> distance_geo;
  std::vector<char> self_pair;
  std::size_t invalid_excluded = 0;       // rows left out when read (is_valid false)

  std::size_t rows() const noexcept { return range.size(); }
  Span<double> row_candidates(std::size_t i) const noexcept { return {candidates.data() + i * heads, heads}; }
  double candidate(std::size_t i, std::size_t m) const noexcept { return candidates[i * heads + m]; }

  void reserve(std::size_t n) {
    scene.reserve(n);
    range.reserve(n);
    heading.reserve(n);
    heading_pred.reserve(n);
    candidates.reserve(n * heads);
  }
  bool has_geo() const noexcept { return !distance_geo.empty(); }
  bool is_self_pair(std::size_t i) const noexcept { return !self_pair.empty() && self_pair[i]; }

  // Checks that every column has one entry per row.
  void validate() const {
    const std::size_t n = rows();
    if (scene.size() != n || heading.size() != n || heading_pred.size() != n || candidates.size() != n * heads) {
      throw InvalidArgument("labelled table columns disagree on the row count");
    }
    if (head_names.size() != heads) throw InvalidArgument("labelled table: head_names does not match heads");
    if ((!distance_geo.empty() && distance_geo.size() != n) || (!self_pair.empty() && self_pair.size() != n)) {
      throw InvalidArgument("labelled table: distance_geo or self_pair does not have one entry per row");
    }
  }

  // The rows listed in `indices`, in that order (scene names kept as they are).
  LabelledTable subset(const std::vector<std::size_t>& indices) const {
    LabelledTable out;
    out.heads = heads;
    out.head_names = head_names;
    out.scene_names = scene_names;
    out.reserve(indices.size());
    for (std::size_t i : indices) {
      out.scene.push_back(scene[i]);
      out.range.push_back(range[i]);
      out.heading.push_back(heading[i]);
      out.heading_pred.push_back(heading_pred[i]);
      out.candidates.insert(out.candidates.end(), candidates.begin() + static_cast<std::ptrdiff_t>(i * heads),
                            candidates.begin() + static_cast<std::ptrdiff_t>((i + 1) * heads));
      if (has_geo()) out.distance_geo.push_back(distance_geo[i]);
      if (!self_pair.empty()) out.self_pair.push_back(self_pair[i]);
    }
    return out;
  }
};

// The challenge metrics of one method on a table.
struct Metrics {
  double distance_rel_error = 0;
  double angle_rel_error = 0;
  double final_error() const noexcept { return 0.5 * (distance_rel_error + angle_rel_error); }
};

// Mean relative errors of per-row distance and heading outputs against the table's labels.
inline Metrics score(const LabelledTable& table, const std::vector<double>& distance,
                     const std::vector<double>& heading) {
  const std::size_t n = table.rows();
  if (distance.size() != n || heading.size() != n) throw InvalidArgument("score: output size differs from the table");
  if (n == 0) throw InvalidArgument("score: empty table");
  double d = 0, a = 0;
  for (std::size_t i = 0; i < n; ++i) {
    d += relative_distance_error(distance[i], table.range[i]);
    a += relative_angle_error(heading[i], table.heading[i]);
  }
  return {d / static_cast<double>(n), a / static_cast<double>(n)};
}

}  // namespace rasr::fit

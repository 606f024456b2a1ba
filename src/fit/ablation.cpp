// The ablation's evaluation: every method of the paper's tables (and rasr's additions) scored on
// one table, and the distance-binned comparison of two of them.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "rasr/fit/pipeline.hpp"
#include "scenes.hpp"

namespace rasr::fit {

void apply_calibration(const Calibration& calibration, const LabelledTable& table, std::vector<double>& distance,
                       std::vector<double>& heading) {
  const std::size_t n = table.rows();
  distance.resize(n);
  heading.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Command c = table.is_self_pair(i) ? Command{} : calibration.command(table.row_candidates(i), table.heading_pred[i]);
    distance[i] = c.distance_m;
    heading[i] = c.heading_deg;
  }
}

const AblationRow& Ablation::at(const std::string& key) const {
  for (const auto& m : methods)
    if (m.key == key) return m;
  throw InvalidArgument("ablation has no method '" + key + "'");
}

Ablation evaluate_ablation(const FitResult& fit, const LabelledTable& table) {
  table.validate();
  if (table.rows() == 0) throw InvalidArgument("evaluate_ablation: no rows to score");
  if (fit.baselines.global_weights.size() != table.heads) {
    throw InvalidArgument("evaluate_ablation: the fit has no baselines (fit_baselines was off) or another head count");
  }
  const std::size_t n = table.rows();
  const Baselines& base = fit.baselines;
  const ConvexStacker<double>& stacker = fit.config.stacker;
  Ablation out;
  out.rows = n;
  out.scenes = detail::count_scenes(table);
  out.invalid_excluded = table.invalid_excluded;
  for (std::size_t i = 0; i < n; ++i) out.self_pairs += table.is_self_pair(i) ? 1 : 0;
  // A row: paper_table 0 for rasr's additions. Self-pairs answer (0, 0), as the runtime does.
  struct Paper {
    int table = 0;  // 0: a rasr addition
    std::string name, states, choice;
  };
  auto add = [&](const Paper& paper, bool calibrated, std::string key, std::string name, std::string proxy,
                 std::string description, auto&& distance_of, bool heading_transform) {
    AblationRow row;
    row.key = std::move(key);
    row.name = std::move(name);
    row.description = std::move(description);
    row.paper_row = paper.table > 0;
    row.paper_table = paper.table;
    row.paper_name = paper.name;
    row.paper_states = paper.states;
    row.rasr_choice = paper.choice;
    row.calibrated = calibrated;
    row.proxy = std::move(proxy);
    row.distance.resize(n);
    row.heading.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const bool self = table.is_self_pair(i);
      row.distance[i] = self ? 0.0 : distance_of(i);
      row.heading[i] = self ? 0.0 : heading_transform ? fit.heading(table.heading_pred[i]) : table.heading_pred[i];
    }
    row.metrics = score(table, row.distance, row.heading);
    out.methods.push_back(std::move(row));
  };
  const Paper addition{};
  const std::string best_name = table.head_names[base.best_head];
  const auto best = [&](std::size_t i) { return table.candidate(i, base.best_head); };
  const auto bucketed = [&](std::size_t i) { return stacker(table.row_candidates(i)).distance; };
  const Calibration calibration = fit.calibration();
  const auto full = [&](std::size_t i) { return calibration.distance(table.row_candidates(i)); };
  // The regimes fitted on an estimate, applied as the calibrator applies them to r.
  const auto regimes = [&](const RegimeCalibrator<double>& rc, double estimate, std::size_t i) {
    const Span<double> c = table.row_candidates(i);
    return rc(stacker.bucket(c), estimate, candidate_spread(c)).distance;
  };
  const auto& gw = base.global_weights;
  const auto mixture = [&](std::size_t i) {
    const Span<double> c = table.row_candidates(i);
    double r = c[0] * gw[0];
    for (std::size_t m = 1; m < gw.size(); ++m) r += c[m] * gw[m];
    return r;
  };
  const auto global = [&](std::size_t i) { return base.global_affine(mixture(i)); };
  const auto global_calibrated = [&](std::size_t i) { return regimes(*base.global_regimes, global(i), i); };
  const auto& cuts = base.best_head_boundaries;
  const auto single = [&](std::size_t i) {
    const double v = best(i);
    const auto b = static_cast<std::size_t>(std::upper_bound(cuts.begin(), cuts.end(), std::abs(v)) - cuts.begin());
    return (*base.best_head_regimes)(b, v, 0.0).distance;
  };
  const bool geo = table.has_geo() && base.geo_affine && base.geo_regimes;
  const std::string mix = "g (one convex mixture of the four heads for all rows)";
  const std::string snapped = "protocol-specific calibration (bucket x sign x spread regimes, snapped) fitted on it";
  const std::string unbounded = "every affine fitted without bounds on scale or bias (baseline.hpp)";
  const std::string global_choice =
      "g's weights fitted by the stacker's objective on all calibration rows; the affine minimises the mean relative "
      "error (weighted-median bias, bracketed scale), " + unbounded;
  // Table 1 of the RASR paper.
  if (geo) {
    add({1, "Raw MASt3R, no calibration", "the frozen geometry's distance without calibration",
         "u = distance_geo: the pose fit's horizontal goal distance, signed by the goal's side of the current view "
         "(ahead +, behind -); raw heading phi"},
        false, "raw_mast3r", "Raw MASt3R, no calibration", "distance_geo",
        "the pose fit's geometric distance as it is; raw heading phi", [&](std::size_t i) { return table.distance_geo[i]; },
        false);
  }
  add({1, "Global scale calibration",
       "a reference comparison on the official evaluation; its method is the global scale calibration of Table 2",
       "the estimate of Table 2's calibrated global row (its angle equals RASR's, so the heading transform); "
       "Table 1's other numbers are the hidden test set's, which rasr cannot score"},
      true, "global_scale_calibration_t1", "Global scale calibration", mix,
      "one affine of g, then the " + snapped + "; heading transform", global_calibrated, true);
  // Table 2.
  const std::string global_states =
      "one affine d = alpha u + beta across the full range; Figure 4's baseline is a global convex combination of the "
      "four candidate heads";
  add({2, "Global scale calibration", global_states, "u = g; " + global_choice + "; heading transform"}, false,
      "global_scale_calibration", "Global scale calibration (w/o protocol-specific calibration)", mix,
      "one unsnapped affine of g; heading transform", global, true);
  add({2, "Global scale calibration", global_states + ", with the protocol-specific calibration",
       "u = g; " + global_choice + "; the regimes (the full method's buckets of |gate|, sign, spread of the four "
       "heads) fitted on the affine's output"},
      true, "global_scale_calibration_calibrated", "Global scale calibration (with protocol-specific calibration)", mix,
      "the affine of g, then the " + snapped + "; heading transform", global_calibrated, true);
  add({2, "Bucketed convex stacking", "Eq. stack: per-bucket convex weights by SLSQP on the relative error, no "
       "protocol-specific calibration",
       fit.candidate_scale != 1 ? fmt::format("weights fitted on the candidates times s0 = {:.6g} (their best pure "
                                              "scale), r = the stack of the candidates themselves", fit.candidate_scale)
                                : std::string("r unsnapped, as the stacker outputs it")},
      false, "bucketed_stacking", "Bucketed convex stacking (w/o protocol-specific calibration)",
      "r (bucketed convex stack of the four heads)", "range-aware convex mixture r, unsnapped; heading transform",
      bucketed, true);
  add({2, "Full RASR", "stacking + regime calibrator (bucket x sign x three spread intervals, Eq. snap) + Eq. heading",
       "each regime's snapped affine searched around its own unconstrained fit (scale times --scale-range, bias "
       "plus --bias-range); the minimum rows per cell and segment (their parent's rule below)"},
      true, "full_rasr", "Full RASR", "r (bucketed convex stack of the four heads)",
      "bucketed stacking + regime calibrator (bucket x sign x spread, snapped); heading transform", full, true);
  add({2, "Best single head", "the best single head replaces the four-head pool",
       "best = lowest calibration error after one global affine of each head; its own gate (quantile cut points "
       "of abs(" + best_name + ") or the given ones), its candidate as the stacked value, one spread segment; regimes fitted on it"},
      true, "best_single_head", "Best single head (calibrated)", best_name,
      "the best head (" + best_name + ") in place of the four-head pool: its gate, its value, one spread segment, "
      "then the " + snapped + "; heading transform",
      single, true);
  add({2, "Raw heading predictor", "full RASR's distance; the heading predictor's phi without Eq. heading",
       "phi as the table's heading_pred"},
      true, "raw_heading_predictor", "Raw heading predictor", "r (bucketed convex stack of the four heads)",
      "full RASR distance; raw heading phi (no heading transform)", full, false);
  // rasr's additions.
  if (geo) {
    const auto geo_map = [&](std::size_t i) { return (*base.geo_affine)(table.distance_geo[i]); };
    add(addition, false, "global_scale_calibration_geo", "Global scale calibration on distance_geo", "distance_geo",
        "one unsnapped affine of the pose fit's geometric distance; heading transform", geo_map, true);
    add(addition, true, "global_scale_calibration_geo_calibrated",
        "Global scale calibration on distance_geo (with protocol-specific calibration)", "distance_geo",
        "the affine of distance_geo, then the " + snapped + "; heading transform",
        [&](std::size_t i) { return regimes(*base.geo_regimes, geo_map(i), i); }, true);
  }
  const auto best_map = [&](std::size_t i) { return base.best_head_affine(best(i)); };
  add(addition, false, "global_scale_calibration_best_head", "Global scale calibration on the best head", best_name,
      "one unsnapped affine of " + best_name + "; heading transform", best_map, true);
  add(addition, true, "global_scale_calibration_best_head_calibrated",
      "Global scale calibration on the best head (with protocol-specific calibration)", best_name,
      "the affine of " + best_name + ", then the " + snapped + "; heading transform",
      [&](std::size_t i) { return regimes(*base.best_head_affine_regimes, best_map(i), i); }, true);
  add(addition, false, "uncalibrated_best_head", "Uncalibrated best head", best_name,
      "raw candidate of " + best_name + "; raw heading phi", best, false);
  add(addition, true, "best_head_global_snap", "Best head + one snapped affine", best_name,
      "one global affine of " + best_name + ", snapped to the 2.5 m grid; heading transform",
      [&](std::size_t i) { return base.best_head_snapped(best(i)); }, true);
  add(addition, false, "global_convex_stacking", "Global convex stacking", mix,
      "g itself (Figure 4's baseline), unsnapped; heading transform", mixture, true);
  add(addition, true, "bucketed_stacking_global_snap", "Bucketed stacking + one snapped affine",
      "r (bucketed convex stack of the four heads)",
      "range-aware mixture r with one global affine, snapped; heading transform",
      [&](std::size_t i) { return base.stacked_snapped(bucketed(i)); }, true);
  if (fit.decoder_fit) {
    // Distance and heading are decoded together, so this row fills both itself.
    const Calibration decoded = fit.decoded_calibration();
    AblationRow row;
    row.key = "full_rasr_protocol_decoder";
    row.name = "Full RASR + protocol decoder";
    row.description = "nearest PairUAV label (heading wrap180(4k), range -k/2) instead of the grid snaps";
    row.calibrated = true;
    row.proxy = "r (bucketed convex stack of the four heads)";
    row.distance.resize(n);
    row.heading.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Command cmd = decoded.command(table.row_candidates(i), table.heading_pred[i]);
      const bool self = table.is_self_pair(i);
      row.distance[i] = self ? 0.0 : cmd.distance_m;
      row.heading[i] = self ? 0.0 : cmd.heading_deg;
    }
    row.metrics = score(table, row.distance, row.heading);
    out.methods.push_back(std::move(row));
  }
  return out;
}

BinComparison compare_by_distance(const LabelledTable& table, const std::vector<double>& method,
                                  const std::vector<double>& baseline, std::vector<double> edges) {
  if (edges.empty()) edges = {0, 5, 10, 20, 35, 55, 80, 110, 133};
  BinComparison out;
  out.edges = edges;
  const std::size_t bins = edges.size() - 1;
  out.counts.assign(bins, 0);
  out.method_error.assign(bins, 0);
  out.baseline_error.assign(bins, 0);
  for (std::size_t i = 0; i < table.rows(); ++i) {
    const double a = std::abs(table.range[i]);
    const auto it = std::upper_bound(edges.begin(), edges.end(), a);
    if (it == edges.begin() || it == edges.end()) continue;
    const std::size_t j = static_cast<std::size_t>(it - edges.begin()) - 1;
    ++out.counts[j];
    out.method_error[j] += relative_distance_error(method[i], table.range[i]);
    out.baseline_error[j] += relative_distance_error(baseline[i], table.range[i]);
  }
  out.reduction.assign(bins, 0);
  for (std::size_t j = 0; j < bins; ++j) {
    if (out.counts[j] == 0) continue;
    out.method_error[j] /= static_cast<double>(out.counts[j]);
    out.baseline_error[j] /= static_cast<double>(out.counts[j]);
    out.reduction[j] = out.baseline_error[j] > 0 ? 1.0 - out.method_error[j] / out.baseline_error[j] : 0.0;
  }
  return out;
}

}  // namespace rasr::fit

#include "rasr/fit/pipeline.hpp"

#include <fmt/format.h>

#include <chrono>
#include <ctime>
#include <future>
#include <time.h>
#include <cmath>
#include <limits>
#include <set>

#include "rasr/fit/cut_points.hpp"
#include "rasr/io/config.hpp"

namespace rasr::fit {
namespace {

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Wall and thread-CPU time per stage of the calling thread.
class Stopwatch {
 public:
  explicit Stopwatch(std::vector<StageTiming>& timings)
      : timings_(timings), start_(clock::now()), cpu_start_(thread_cpu_seconds()) {}
  void lap(const std::string& stage, bool concurrent = false) {
    const auto now = clock::now();
    const double cpu = thread_cpu_seconds();
    timings_.push_back({stage, std::chrono::duration<double>(now - start_).count(), cpu - cpu_start_, concurrent});
    start_ = now;
    cpu_start_ = cpu;
  }
  void reset() {
    start_ = clock::now();
    cpu_start_ = thread_cpu_seconds();
  }

 private:
  using clock = std::chrono::steady_clock;
  std::vector<StageTiming>& timings_;
  clock::time_point start_;
  double cpu_start_;
};

BucketWeights fit_bucket(const WeightProblem& problem, const FitOptions& options) {
  BucketWeights out;
  out.rows = problem.rows();
  const bool run_slsqp = options.solver == WeightSolver::slsqp || options.compare_solvers;
  const bool run_exact = options.solver == WeightSolver::exact || options.compare_solvers;
  WeightFit slsqp, exact;
  if (run_slsqp) {
    slsqp = fit_weights_slsqp(problem, options.slsqp_max_evaluations, options.slsqp_ftol_abs);
    out.slsqp_objective = slsqp.objective;
    out.slsqp_evaluations = slsqp.evaluations;
  }
  if (run_exact) {
    exact = fit_weights_exact(problem);
    out.exact_objective = exact.objective;
    out.exact_iterations = exact.evaluations;
  }
  out.weights = options.solver == WeightSolver::exact ? exact.weights : slsqp.weights;
  return out;
}

nlohmann::json json_other_solver(WeightSolver s) {
  return solver_name(s == WeightSolver::exact ? WeightSolver::slsqp : WeightSolver::exact);
}

std::size_t count_scenes(const LabelledTable& table) {
  return std::set<std::uint32_t>(table.scene.begin(), table.scene.end()).size();
}

// What the six steps of one fit share: the table, the options, each row's bucket, the
// regime rows (stacked distances) and the result being built, with the wall clock of its steps.
struct CalibrationFit {
  CalibrationFit(const LabelledTable& table_, const FitOptions& options_)
      : table(table_), options(options_), n(table_.rows()), h(table_.heads), watch(result.timings) {}
  const LabelledTable& table;
  const FitOptions& options;
  const std::size_t n, h;
  FitResult result;
  Stopwatch watch;
  std::vector<double> boundaries;
  std::size_t buckets = 0;
  std::vector<std::size_t> bucket;  // each row's
  RegimeRows regime_rows;
};

// 1. Range-proxy cut points, and each row's bucket.
void fit_cut_points(CalibrationFit& c) {
  const std::size_t n = c.n;
  std::vector<double> gate(n);
  for (std::size_t i = 0; i < n; ++i) gate[i] = c.options.gate.value(c.table.row_candidates(i));
  c.boundaries = c.options.boundaries;
  if (c.boundaries.empty()) {
    if (c.options.buckets < 1) throw InvalidArgument("fit: buckets must be >= 1");
    c.boundaries = range_cut_points(gate, c.options.buckets);
  } else {
    check_cut_points(c.boundaries, "boundaries");
  }
  c.buckets = c.boundaries.size() + 1;
  c.bucket.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.bucket[i] = static_cast<std::size_t>(
        std::upper_bound(c.boundaries.begin(), c.boundaries.end(), std::abs(gate[i])) - c.boundaries.begin());
  }
  c.watch.lap("cut_points");
}

// 2. Convex weights: all rows, then per bucket (global weights below the minimum count), on the
//    candidates times s0 when normalise_candidate_scale is on.
void fit_convex_weights(CalibrationFit& c) {
  FitResult& fit = c.result;
  const LabelledTable& table = c.table;
  double s0 = 1;
  if (c.options.normalise_candidate_scale) {
    std::vector<double> mean(c.n);
    for (std::size_t i = 0; i < c.n; ++i) {
      const Span<double> row = table.row_candidates(i);
      double total = 0;
      for (double v : row) total += v;
      mean[i] = total / static_cast<double>(row.size());
    }
    const double s = best_pure_scale(mean, table.range);
    if (s > 0 && std::isfinite(s)) s0 = s;  // a sign flip or no signal: the candidates as they are
  }
  fit.candidate_scale = s0;
  std::vector<double> scaled(c.h);
  auto row = [&](std::size_t i) {
    const Span<double> v = table.row_candidates(i);
    for (std::size_t m = 0; m < c.h; ++m) scaled[m] = v[m] * s0;
    return Span<double>(scaled.data(), scaled.size());
  };
  WeightProblem all{c.h, {}, {}};
  for (std::size_t i = 0; i < c.n; ++i) all.add(row(i), table.range[i]);
  fit.global_weights = fit_bucket(all, c.options);
  std::vector<WeightProblem> problems(c.buckets, WeightProblem{c.h, {}, {}});
  for (std::size_t i = 0; i < c.n; ++i) problems[c.bucket[i]].add(row(i), table.range[i]);
  std::vector<std::vector<double>> weights(c.buckets);
  for (std::size_t b = 0; b < c.buckets; ++b) {
    BucketWeights bw;
    if (problems[b].rows() < c.options.min_bucket_rows) {
      bw = fit.global_weights;
      bw.rows = problems[b].rows();
      bw.fallback = true;
    } else {
      bw = fit_bucket(problems[b], c.options);
    }
    bw.bucket = b;
    weights[b] = bw.weights;
    fit.bucket_weights.push_back(std::move(bw));
  }
  fit.config.stacker = ConvexStacker<double>(c.options.gate, c.boundaries, weights);
  fit.config.head_names = table.head_names;
  fit.config.mode = "bucket_sign_stdseg_snap";
  fit.config.stacker_name = fmt::format("rasr_fit_{}_{}buckets", solver_name(c.options.solver), c.buckets);
  c.watch.lap("convex_weights");
}

// 3. Regime calibrator on the stacked distances.
void fit_regime_calibrator(CalibrationFit& c) {
  const LabelledTable& table = c.table;
  RegimeRows& rows = c.regime_rows;
  rows.bucket = c.bucket;
  rows.stacked.resize(c.n);
  rows.spread.resize(c.n);
  rows.truth = table.range;
  for (std::size_t i = 0; i < c.n; ++i) {
    rows.stacked[i] = c.result.config.stacker.combine(table.row_candidates(i), c.bucket[i]);
    rows.spread[i] = candidate_spread(table.row_candidates(i));
  }
  c.result.config.regimes = fit_regimes(c.buckets, rows, c.options.regimes, &c.result.regime_entries);
  c.watch.lap("regime_calibrator");
}

// 4. Ablation baselines.
void fit_ablation_baselines(CalibrationFit& c) {
  const LabelledTable& table = c.table;
  const std::size_t n = c.n;
  Baselines& base = c.result.baselines;
  std::vector<double> proxy(n), mapped(n);
  auto regimes_on = [&](std::vector<double> estimate) {
    RegimeRows rows = c.regime_rows;
    rows.stacked = std::move(estimate);
    return fit_regimes(c.buckets, rows, c.options.regimes);
  };
  // The global convex combination g (one set of weights, the stacker's objective) and one affine
  // of it: Table 2's global rows.
  base.global_weights = c.result.global_weights.weights;
  for (std::size_t i = 0; i < n; ++i) {
    const Span<double> v = table.row_candidates(i);
    double g = 0;
    for (std::size_t m = 0; m < c.h; ++m) g += v[m] * base.global_weights[m];
    proxy[i] = g;
  }
  base.global_affine = fit_global_affine(proxy, table.range).map;
  for (std::size_t i = 0; i < n; ++i) mapped[i] = base.global_affine(proxy[i]);
  base.global_regimes = regimes_on(mapped);

  // The best head: the lowest error after its own global affine.
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t m = 0; m < c.h; ++m) {
    for (std::size_t i = 0; i < n; ++i) proxy[i] = table.candidate(i, m);
    const GlobalAffineFit f = fit_global_affine(proxy, table.range);
    if (f.objective < best) {
      best = f.objective;
      base.best_head = m;
      base.best_head_affine = f.map;
    }
  }
  for (std::size_t i = 0; i < n; ++i) proxy[i] = table.candidate(i, base.best_head);
  // It replaces the pool: its gate's cut points, its value as the stack, one spread segment.
  base.best_head_boundaries = c.options.boundaries.empty() ? range_cut_points(proxy, c.buckets) : c.boundaries;
  RegimeRows single;
  single.bucket.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    single.bucket[i] = static_cast<std::size_t>(std::upper_bound(base.best_head_boundaries.begin(),
                                                                 base.best_head_boundaries.end(), std::abs(proxy[i])) -
                                                base.best_head_boundaries.begin());
  }
  single.stacked = proxy;
  single.spread.assign(n, 0.0);
  single.truth = table.range;
  RegimeFitOptions one_segment = c.options.regimes;
  one_segment.segments = 1;
  base.best_head_regimes = fit_regimes(base.best_head_boundaries.size() + 1, single, one_segment);
  base.best_head_snapped = fit_affine_snap(proxy, table.range, c.options.regimes.affine).rule;
  for (std::size_t i = 0; i < n; ++i) mapped[i] = base.best_head_affine(proxy[i]);
  base.best_head_affine_regimes = regimes_on(mapped);
  base.stacked_snapped = fit_affine_snap(c.regime_rows.stacked, table.range, c.options.regimes.affine).rule;
  if (table.has_geo()) {
    base.geo_affine = fit_global_affine(table.distance_geo, table.range).map;
    for (std::size_t i = 0; i < n; ++i) mapped[i] = (*base.geo_affine)(table.distance_geo[i]);
    base.geo_regimes = regimes_on(mapped);
  }
  c.watch.lap("baselines");
}

// 5. The heading transform, with its own wall clock (it may run on its own thread).
HeadingFit fit_heading(const CalibrationFit& c, std::vector<StageTiming>& timing) {
  Stopwatch heading_watch(timing);
  HeadingFit result = fit_heading_transform(c.table.heading_pred, c.table.heading, c.options.heading);
  heading_watch.lap("heading_transform", c.options.parallel);
  return result;
}

// 6. Protocol decoder (beyond the released method): decodes the continuous estimate of the
//    fitted calibration to the nearest PairUAV label; weights by grid search on the final score.
void fit_decoder(CalibrationFit& c) {
  const LabelledTable& table = c.table;
  const std::size_t n = c.n;
  c.watch.reset();
  const Calibration calibration = c.result.calibration();
  const std::size_t stride = std::max<std::size_t>(
      1, (n + c.options.decoder_max_rows - 1) / std::max<std::size_t>(1, c.options.decoder_max_rows));
  std::vector<DecoderSample<double>> samples;
  samples.reserve(n / stride + 1);
  for (std::size_t i = 0; i < n; i += stride) {
    const Span<double> candidates = table.row_candidates(i);
    const Command released = calibration.command(candidates, table.heading_pred[i]);
    const auto [heading, distance] = calibration.continuous_estimate(candidates, table.heading_pred[i]);
    samples.push_back({heading, distance, released.heading_deg, released.distance_m, table.heading[i], table.range[i]});
  }
  c.result.decoder_fit = fit_protocol_decoder(samples);
  c.watch.lap("protocol_decoder");
}

}  // namespace

double FitResult::total_seconds() const {
  double total = 0;
  for (const auto& t : timings)
    if (!t.concurrent) total += t.seconds;
  return total;
}

double FitResult::total_cpu_seconds() const {
  double total = 0;
  for (const auto& t : timings) total += t.cpu_seconds;
  return total;
}

FitResult fit_calibration(const LabelledTable& table, const FitOptions& options) {
  table.validate();
  if (table.rows() == 0) throw InvalidArgument("fit_calibration: the calibration table has no rows");
  if (options.gate.kind == Gate::Kind::head && options.gate.head >= table.heads) {
    throw InvalidArgument("gate " + options.gate.name() + " names a head beyond the " + std::to_string(table.heads) +
                          " heads");
  }
  CalibrationFit c(table, options);
  FitResult& fit = c.result;
  fit.rows = c.n;
  fit.scenes = count_scenes(table);
  c.watch.reset();
  fit_cut_points(c);
  // The heading transform depends on nothing else: fit it beside the distance steps.
  std::vector<StageTiming> heading_timing;
  std::future<HeadingFit> heading_future;
  if (options.parallel) heading_future = std::async(std::launch::async, [&] { return fit_heading(c, heading_timing); });
  fit_convex_weights(c);
  fit_regime_calibrator(c);
  if (options.fit_baselines) fit_ablation_baselines(c);
  // 5. Heading transform (joined here when it ran on its own thread).
  if (options.parallel) {
    fit.heading_fit = heading_future.get();
    c.watch.lap("wait_for_heading_transform");
  } else {
    fit.heading_fit = fit_heading(c, heading_timing);
    c.watch.reset();
  }
  fit.timings.insert(fit.timings.end(), heading_timing.begin(), heading_timing.end());
  fit.heading = fit.heading_fit.transform;
  if (options.fit_decoder) fit_decoder(c);
  return std::move(fit);
}

void apply_protocol(FitOptions& options, const std::string& protocol) {
  if (protocol == "rasr") return;
  if (protocol != "paper") throw InvalidArgument("unknown protocol \"" + protocol + "\": use paper or rasr");
  options.solver = WeightSolver::slsqp;
  options.compare_solvers = false;
  options.slsqp_max_evaluations = 300;
  options.slsqp_ftol_abs = 1e-6;
  options.gate = Gate::parse("head0");
  options.buckets = 7;
  options.normalise_candidate_scale = false;
  options.heading.snap_steps = {20.0};  // Eq. heading fixes the 20-degree grid
}

nlohmann::json protocol_json(const FitOptions& options, const std::string& protocol) {
  std::string steps;
  for (double s : options.heading.snap_steps) steps += fmt::format("{}{:g}", steps.empty() ? "" : ", ", s);
  const auto& affine = options.regimes.affine;
  // What the paper leaves open and rasr decides, whatever the preset.
  const std::vector<std::string> choices = {
      fmt::format("heading snap step searched among {{{}}} degrees (0: none){}", steps,
                  options.heading.snap_steps == std::vector<double>{20.0} ? " (the paper's Eq. heading: 20)" : ""),
      fmt::format("heading transform's scale and bias fitted on the calibration rows (scale grid [{:g}, {:g}], bias "
                  "[{:g}, {:g}] degrees); the paper states 1.014 and 1.2",
                  options.heading.scales.min, options.heading.scales.max, options.heading.bias_min, options.heading.bias_max),
      options.boundaries.empty() ? fmt::format("cut points: {} calibration quantiles of |{}| (the paper states its "
                                               "six values: --cut-points paper)",
                                               options.buckets - 1, options.gate.name())
                                 : options.boundaries == paper_cut_points()
                                       ? std::string("cut points: the paper's six stated values (--cut-points paper)")
                                       : std::string("cut points given explicitly"),
      fmt::format("regime rules: snapped affine per (bucket, sign, spread segment), scale searched over the "
                  "unconstrained fit's scale times [{:g}, {:g}] (steps {:g}, {:g}), bias over its bias + [{:g}, {:g}] m",
                  affine.scales.min, affine.scales.max, affine.scales.coarse, affine.scales.fine, affine.bias_min,
                  affine.bias_max),
      fmt::format("spread segments: {} calibration quantiles of the four heads' population std per (bucket, sign) "
                  "cell; a cell or segment under {} / {} rows takes its parent's rule; a bucket under {} rows takes "
                  "the global weights",
                  options.regimes.segments, options.regimes.min_cell_rows, options.regimes.min_segment_rows,
                  options.min_bucket_rows),
      options.normalise_candidate_scale
          ? std::string("convex weights fitted on the candidates times their best pure scale s0 (scale-free)")
          : std::string("convex weights fitted on the candidates as they are (the paper's objective)"),
      "sign of r for the regime: r >= 0 is positive",
      "the angle metric's floor max(|h|, 0.5) degrees: rasr's assumption (the paper defines the 0.5 floor for the "
      "distance only; the release's code has no angle metric, its one floor is RANGE_CLIP = 0.5 for the distance)",
      "best single head: the lowest calibration error after one global affine of each head",
      "global scale calibration's proxy u: the global convex combination of the four heads"};
  return {{"protocol", protocol},
          {"solver", solver_name(options.solver)},
          {"slsqp_tolerance", options.slsqp_ftol_abs > 0 ? fmt::format("ftol_abs {:g} (scipy's default)", options.slsqp_ftol_abs)
                                                         : std::string("ftol_rel 1e-12, xtol_rel 1e-10")},
          {"slsqp_max_evaluations", options.slsqp_max_evaluations},
          {"compared_with", options.compare_solvers ? json_other_solver(options.solver) : nlohmann::json()},
          {"gate", options.gate.name()},
          {"heading_snap_steps", options.heading.snap_steps},
          {"normalise_candidate_scale", options.normalise_candidate_scale},
          {"cut_points", options.boundaries.empty()
                             ? fmt::format("{} quantile cut points of |{}| on the calibration rows", options.buckets - 1,
                                           options.gate.name())
                             : fmt::format("explicit{}", options.boundaries == paper_cut_points() ? " (the paper's)" : "")},
          {"rasr_choices", choices}};
}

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
  out.scenes = count_scenes(table);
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

Calibration FitResult::decoded_calibration() const {
  if (!decoder_fit) throw InvalidArgument("decoded_calibration: the fit has no protocol decoder (fit_decoder was off)");
  Calibration calibration = this->calibration();
  DecoderChoice choice;
  choice.kind = DecoderChoice::Kind::protocol_manifold;
  choice.protocol = decoder_fit->decoder;
  calibration.set_decoder(choice);
  return calibration;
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

void save_fitted_config(const std::filesystem::path& dir, const FitResult& fit, const nlohmann::json& provenance) {
  io::CalibrationConfig config = fit.config;
  config.metadata["model_type"] = "rasr_pairuav_protocol_specific_calibration";
  config.metadata["fitted_by"] = "rasr-fit";
  config.metadata["fit_rows"] = fit.rows;
  config.metadata["fit_scenes"] = fit.scenes;
  if (!provenance.is_null()) config.metadata["provenance"] = provenance;
  io::save_calibration_config(dir / "lastmeter_config.json", config);
  nlohmann::json meta = {{"model_type", "rasr_pairuav_heading_output_transform"},
                         {"name", "rasr_fit_heading_transform"},
                         {"fit_metrics", {{"angle_rel_error", fit.heading_fit.objective}, {"valid_rows", fit.rows}}}};
  io::save_heading_transform(dir / "heading_transform.json", fit.heading, meta);
  if (fit.decoder_fit) {
    // The same calibration with the fitted protocol decoder selected, for rasr-calibrate --calibration.
    config.decoder.kind = DecoderChoice::Kind::protocol_manifold;
    config.decoder.protocol = fit.decoder_fit->decoder;
    io::save_calibration_config(dir / "lastmeter_config_decoder.json", config);
  }
}

}  // namespace rasr::fit

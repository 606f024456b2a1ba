// The calibration fit: its six steps over one context, each timed (wall and thread CPU).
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
#include "scenes.hpp"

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
  fit.scenes = detail::count_scenes(table);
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

Calibration FitResult::decoded_calibration() const {
  if (!decoder_fit) throw InvalidArgument("decoded_calibration: the fit has no protocol decoder (fit_decoder was off)");
  Calibration calibration = this->calibration();
  DecoderChoice choice;
  choice.kind = DecoderChoice::Kind::protocol_manifold;
  choice.protocol = decoder_fit->decoder;
  calibration.set_decoder(choice);
  return calibration;
}

}  // namespace rasr::fit

#pragma once
// Label-manifold ("protocol") decoding, an optional replacement for the released grid snaps.
//
// PairUAV labels lie on a 1-D manifold: for an integer step k in [-264, 264] the heading is
// wrap180(4 k) degrees and the signed range is -k/2 metres. The released method snaps distance
// and heading independently (2.5 m and 20 degree grids). The protocol decoder instead takes the
// continuous estimate (heading h, distance d) - the heading transform and the regime affine map
// *before* their snaps - and returns the admissible label k* minimising
//
//   cost(k) = w_h * e_h(k) + w_d * e_d(k),
//   e_h(k) = |wrap180(h - heading(k))| / max(|heading(k)|, angle_floor)     (relative = true)
//   e_d(k) = |d - range(k)|            / max(|range(k)|, distance_floor)
//
// i.e. the PairUAV relative errors the pair would score if k were its label (relative = false
// uses plain degrees and metres). Ties go to the smaller |k|, then the smaller k. When the best
// cost exceeds max_cost the caller's released (snapped) command is kept. w_h, w_d and max_cost
// are fitted on a labelled calibration set by fit_protocol_decoder() (grid search on the
// PairUAV final score).
//
// In lastmeter_config.json the optional "decoder" entry selects it:
//   "decoder": {"kind": "protocol_manifold", "heading_weight": 2.0, "distance_weight": 1.0,
//               "max_cost": 0.5, "relative": true}
// "kind": "grid_snap" (or no entry) is the released behaviour. rasr::io reads and writes that
// entry (io/config.hpp: parse_decoder, to_json).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/heading.hpp"
#include "rasr/metrics.hpp"

RASR_EXACT_BEGIN

namespace rasr {

// heading(k) = wrap180(heading_step * k), range(k) = range_step * k, k in [k_min, k_max].
template <class Scalar = double>
struct ProtocolManifold {
  int k_min = -264;
  int k_max = 264;
  Scalar heading_step = 4;    // degrees per step
  Scalar range_step = -0.5;   // metres per step

  Scalar heading(int k) const noexcept { return wrap180(heading_step * static_cast<Scalar>(k)); }
  Scalar range(int k) const noexcept {
    const Scalar r = range_step * static_cast<Scalar>(k);
    return r == Scalar(0) ? Scalar(0) : r;  // never -0.0
  }
  std::size_t size() const noexcept { return static_cast<std::size_t>(k_max - k_min + 1); }
};

template <class Scalar = double>
struct ProtocolDecoder {
  struct Result {
    int k = 0;
    Scalar heading = 0;   // degrees, [-180, 180)
    Scalar distance = 0;  // metres
    Scalar cost = 0;
    bool decoded = true;  // false: cost above max_cost, the fallback was returned
  };

  ProtocolManifold<Scalar> manifold;
  Scalar heading_weight = 1;
  Scalar distance_weight = 1;
  Scalar max_cost = std::numeric_limits<Scalar>::infinity();
  bool relative = true;
  Scalar angle_floor = Scalar(0.5);
  Scalar distance_floor = Scalar(0.5);

  Scalar cost(int k, Scalar heading_deg, Scalar distance_m) const noexcept {
    const Scalar hk = manifold.heading(k), dk = manifold.range(k);
    Scalar eh = std::abs(wrap180(heading_deg - hk));
    Scalar ed = std::abs(distance_m - dk);
    if (relative) {
      eh /= std::max(std::abs(hk), angle_floor);
      ed /= std::max(std::abs(dk), distance_floor);
    }
    return heading_weight * eh + distance_weight * ed;
  }

  // The admissible label nearest to (heading_deg, distance_m) under the cost. Non-finite
  // inputs are not decoded (the fallback is returned).
  Result decode(Scalar heading_deg, Scalar distance_m, Scalar fallback_heading, Scalar fallback_distance) const noexcept {
    Result best;
    best.cost = std::numeric_limits<Scalar>::infinity();
    if (std::isfinite(heading_deg) && std::isfinite(distance_m)) {
      for (int k = manifold.k_min; k <= manifold.k_max; ++k) {
        const Scalar c = cost(k, heading_deg, distance_m);
        const bool better = c < best.cost ||
                            (c == best.cost && (std::abs(k) < std::abs(best.k) || (std::abs(k) == std::abs(best.k) && k < best.k)));
        if (better) {
          best.cost = c;
          best.k = k;
        }
      }
    }
    if (!(best.cost <= max_cost)) {
      best.decoded = false;
      best.heading = fallback_heading;
      best.distance = fallback_distance;
      return best;
    }
    best.heading = manifold.heading(best.k);
    best.distance = manifold.range(best.k);
    return best;
  }

  Result decode(Scalar heading_deg, Scalar distance_m) const noexcept {
    return decode(heading_deg, distance_m, heading_deg, distance_m);
  }

  void validate(const std::string& where) const {
    if (manifold.k_min > manifold.k_max) throw ConfigError(where + ": k_min must be <= k_max");
    if (!std::isfinite(manifold.heading_step) || !std::isfinite(manifold.range_step) || manifold.range_step == 0) {
      throw ConfigError(where + ": heading_step_deg and range_step_m must be finite, range_step_m non-zero");
    }
    if (!(heading_weight >= 0) || !std::isfinite(heading_weight) || !(distance_weight >= 0) ||
        !std::isfinite(distance_weight) || heading_weight + distance_weight == 0) {
      throw ConfigError(where + ": heading_weight and distance_weight must be finite, >= 0 and not both 0");
    }
    if (std::isnan(max_cost) || max_cost < 0) throw ConfigError(where + ": max_cost must be >= 0 (or null for no limit)");
    if (!(angle_floor > 0) || !(distance_floor > 0)) throw ConfigError(where + ": angle_floor and distance_floor must be > 0");
  }
};

// The "decoder" entry of lastmeter_config.json.
struct DecoderChoice {
  enum class Kind { grid_snap, protocol_manifold };
  Kind kind = Kind::grid_snap;  // the released behaviour
  ProtocolDecoder<double> protocol;

  bool enabled() const noexcept { return kind == Kind::protocol_manifold; }
};

// ----- fitting on a labelled calibration set -------------------------------------------------

template <class Scalar = double>
struct DecoderSample {
  Scalar heading = 0, distance = 0;                    // continuous estimate (before the snaps)
  Scalar fallback_heading = 0, fallback_distance = 0;  // the released (snapped) command
  Scalar true_heading = 0, true_distance = 0;          // the label
};

struct DecoderFitOptions {
  // Heading weights tried (distance weight 1): 10^e for e in [min_exp, max_exp] step exp_step.
  double min_exp = -3, max_exp = 3, exp_step = 0.25;
  // max_cost tried: no limit and these quantiles of the best decoding cost.
  std::vector<double> cost_quantiles = {0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99};
  bool relative = true;
  MetricsOptions metrics;
};

struct DecoderFit {
  ProtocolDecoder<double> decoder;
  Metrics decoded;        // the fitted decoder on the calibration set
  Metrics released;       // the fallback (released snaps) on the same rows
  std::size_t decoded_rows = 0;  // rows under max_cost
};

// Grid search of heading_weight and max_cost minimising the PairUAV final score. Throws
// rasr::InvalidArgument for an empty set.
template <class Scalar>
DecoderFit fit_protocol_decoder(const std::vector<DecoderSample<Scalar>>& samples, const DecoderFitOptions& options = {},
                                const ProtocolManifold<double>& manifold = {}) {
  if (samples.empty()) throw InvalidArgument("fit_protocol_decoder: no calibration samples");
  DecoderFit best;
  {
    MetricsAccumulator released(options.metrics);
    for (const auto& s : samples) {
      released.add(s.fallback_heading, s.fallback_distance, s.true_heading, s.true_distance);
    }
    best.released = released.result();
  }
  double best_score = std::numeric_limits<double>::infinity();
  const std::size_t n = samples.size();
  std::vector<typename ProtocolDecoder<double>::Result> decoded(n);
  std::vector<double> costs(n);
  const int steps = static_cast<int>(std::floor((options.max_exp - options.min_exp) / options.exp_step + 1e-9)) + 1;
  for (int s = 0; s < steps; ++s) {
    ProtocolDecoder<double> d;
    d.manifold = manifold;
    d.relative = options.relative;
    d.angle_floor = options.metrics.angle_floor;
    d.distance_floor = options.metrics.distance_floor;
    d.heading_weight = std::pow(10.0, options.min_exp + s * options.exp_step);
    d.distance_weight = 1;
    for (std::size_t i = 0; i < n; ++i) {
      decoded[i] = d.decode(samples[i].heading, samples[i].distance);
      costs[i] = decoded[i].cost;
    }
    std::vector<double> thresholds = {std::numeric_limits<double>::infinity()};
    std::vector<double> sorted = costs;
    std::sort(sorted.begin(), sorted.end());
    for (double q : options.cost_quantiles) {
      const std::size_t idx = std::min(n - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(n - 1))));
      thresholds.push_back(sorted[idx]);
    }
    for (double limit : thresholds) {
      MetricsAccumulator acc(options.metrics);
      std::size_t used = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const auto& x = samples[i];
        if (decoded[i].cost <= limit) {
          acc.add(decoded[i].heading, decoded[i].distance, x.true_heading, x.true_distance);
          ++used;
        } else {
          acc.add(x.fallback_heading, x.fallback_distance, x.true_heading, x.true_distance);
        }
      }
      const Metrics m = acc.result();
      if (m.final_score < best_score) {
        best_score = m.final_score;
        best.decoder = d;
        best.decoder.max_cost = limit;
        best.decoded = m;
        best.decoded_rows = used;
      }
    }
  }
  return best;
}

}  // namespace rasr

RASR_EXACT_END

#pragma once
// SYNTHETIC PairUAV-like benchmark data (not real measurements): labelled pairs for tests, the
// calibration benchmark and the demo.
//
// Labels lie on the challenge manifold: an integer step k with |k| <= 264 and |k| a multiple of
// 5 or one less (0, ±4, ±5, ±9, ±10, ...), range = -k/2 m, heading = wrap180(4k) deg. Each scene
// has its own small scale error shared by all heads; each pair a lognormal difficulty that
// scales the noise of every head (so the candidates' spread tells how hard a pair is). The four
// distance candidates have head-specific biases and noise that change with |range| and sign:
//   head a: accurate at short range, over-reads near, under-reads far;
//   head b: biased low at short range, drifting high with range, noisy;
//   head c: poor near, best far (a mid-range bulge);
//   head d: good at mid range, a sign-dependent bias.
// so one global affine map of one proxy leaves residuals that vary with range, and a per-bucket
// mixture plus per-regime corrections recovers most of them. The heading estimate is a
// miscalibrated (scale 1/1.012, bias -1 deg) noisy copy of the true heading with 2% outliers.
// Optional feature rows: `feature_count` values, each a noisy function of the label (linear,
// logarithmic, signed square root, heading sin/cos, or pure noise), for head training.
//
// Every row is drawn from its own counter-seeded stream (seed, row), so a row's values do not
// depend on the row count, on which columns are written, or on the platform (no std::
// distributions, whose output is implementation-defined).
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rasr/fit/table.hpp"
#include "rasr/heading.hpp"
#include "rasr/heading_estimators.hpp"

namespace rasr::fit {

// Largest |k| of the challenge grid.
constexpr int kMaxStep = 264;

// True when k is a step of the challenge grid.
constexpr bool on_pairuav_grid(int k) noexcept {
  const int a = k < 0 ? -k : k;
  return a <= kMaxStep && (a % 5 == 0 || a % 5 == 4);
}

// All grid steps in increasing order.
inline std::vector<int> pairuav_steps() {
  std::vector<int> steps;
  for (int k = -kMaxStep; k <= kMaxStep; ++k)
    if (on_pairuav_grid(k)) steps.push_back(k);
  return steps;
}

inline double step_range(int k) noexcept { return -0.5 * k; }
inline double step_heading(int k) noexcept { return wrap180(4.0 * k); }

// Deterministic counter-based random numbers (splitmix64), platform independent.
class SplitMix {
 public:
  explicit SplitMix(std::uint64_t seed) noexcept : state_(seed) {}
  static std::uint64_t mix(std::uint64_t z) noexcept {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // A stream for (seed, a, b): independent streams for scenes, rows and features.
  static SplitMix stream(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0) noexcept {
    return SplitMix(mix(mix(seed + 0x9e3779b97f4a7c15ULL * (a + 1)) ^ (b * 0xd1b54a32d192ed03ULL)));
  }
  std::uint64_t next() noexcept { return mix(state_ += 0x9e3779b97f4a7c15ULL); }
  // Uniform in [0, 1).
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  // Standard normal (Box-Muller, one value per call).
  double normal() noexcept {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  std::size_t below(std::size_t n) noexcept { return static_cast<std::size_t>(uniform() * static_cast<double>(n)); }

 private:
  std::uint64_t state_;
};

struct SyntheticConfig {
  std::uint64_t seed = 2026;
  std::size_t rows = 60000;
  std::size_t scenes = 120;
  std::size_t feature_count = 0;    // 0: no feature rows; 422 for the descriptor layout
  double near_fraction = 0.4;       // share of labels drawn from |k| <= 60 (the rest uniform)
  double heading_outlier_rate = 0.02;
  double invalid_feature_rate = 0.01;  // feature rows marked is_valid = false

  void validate() const {
    if (rows == 0) throw InvalidArgument("synthetic: rows must be > 0");
    if (scenes == 0 || scenes > rows) throw InvalidArgument("synthetic: scenes must be in [1, rows]");
    if (!(near_fraction >= 0 && near_fraction <= 1)) throw InvalidArgument("synthetic: near_fraction must be in [0, 1]");
    if (!(heading_outlier_rate >= 0 && heading_outlier_rate <= 1)) {
      throw InvalidArgument("synthetic: heading_outlier_rate must be in [0, 1]");
    }
  }
};

struct SyntheticRow {
  std::uint32_t scene = 0;
  int step = 0;
  double range = 0;
  double heading = 0;
  std::array<double, 4> candidates{};
  double heading_pred = 0;
  // The pose fit's geometric distance: metric but biased (short by about 40%, compressed at range,
  // a per-scene scale) and noisy, the way frozen geometry's scale is (the paper's "Raw MASt3R"),
  // through the pose fit's own rule from a synthetic estimate of the goal camera's centre.
  double distance_geo = 0;
};

class SyntheticGenerator {
 public:
  explicit SyntheticGenerator(SyntheticConfig config) : config_(config), steps_(pairuav_steps()) {
    config_.validate();
    for (int k : steps_)
      if (std::abs(k) <= 60) near_steps_.push_back(k);
  }

  const SyntheticConfig& config() const noexcept { return config_; }

  // Rows are grouped in contiguous scene blocks of (almost) equal size.
  std::uint32_t scene_of(std::size_t row) const noexcept {
    return static_cast<std::uint32_t>(row * config_.scenes / config_.rows);
  }
  static std::string scene_name(std::uint32_t scene) { return "synthetic_scene_" + std::to_string(scene); }

  // Relative bias and noise scale (m) of head m at true distance d.
  static double head_bias(std::size_t m, double d) noexcept {
    const double x = std::abs(d) / 132.0;
    switch (m) {
      case 0: return 0.10 * std::exp(-x * 8.0) - 0.06 * x;
      case 1: return -0.08 * std::exp(-x * 6.0) + 0.07 * x;
      case 2: return 0.05 * std::sin(x * 3.14159265358979) + 0.02 * std::exp(-x * 10.0);
      default: return (d < 0 ? 0.05 : -0.03) + 0.03 * (x - 0.5) * (x - 0.5);
    }
  }
  static double head_noise(std::size_t m, double d) noexcept {
    const double a = std::abs(d);
    switch (m) {
      case 0: return 0.25 + 0.030 * a;
      case 1: return 0.60 + 0.022 * a;
      case 2: return 1.40 + 0.008 * a;
      default: return 0.70 + 0.014 * std::abs(a - 50.0) + 0.004 * a;
    }
  }
  static double head_offset(std::size_t m) noexcept {
    constexpr double offsets[4] = {0.20, -0.35, 0.60, -0.10};
    return offsets[m];
  }

  SyntheticRow row(std::size_t i) const {
    SyntheticRow r;
    r.scene = scene_of(i);
    SplitMix scene_rng = SplitMix::stream(config_.seed, 1, r.scene);
    const double scene_scale = 0.015 * scene_rng.normal();
    const double scene_heading = 0.3 * scene_rng.normal();

    SplitMix rng = SplitMix::stream(config_.seed, 2, i);
    const bool near = rng.uniform() < config_.near_fraction;
    r.step = near ? near_steps_[rng.below(near_steps_.size())] : steps_[rng.below(steps_.size())];
    r.range = step_range(r.step);
    r.heading = step_heading(r.step);
    const double difficulty = std::exp(0.45 * rng.normal());
    const double shared = rng.normal();
    for (std::size_t m = 0; m < 4; ++m) {
      const double own = rng.normal();
      const double noise = difficulty * head_noise(m, r.range) * (0.55 * shared + 0.835 * own);
      r.candidates[m] = r.range * (1.0 + head_bias(m, r.range) + scene_scale) + head_offset(m) + noise;
    }
    const double heading_noise = 0.8 * difficulty * rng.normal();
    if (rng.uniform() < config_.heading_outlier_rate) {
      r.heading_pred = wrap180(360.0 * rng.uniform());
    } else {
      r.heading_pred = wrap180((r.heading + 1.0) / 1.012 + scene_heading + heading_noise);
    }
    // Its own streams, so the other columns are those of tables made before it existed.
    SplitMix geo_scene = SplitMix::stream(config_.seed, 6, r.scene);
    SplitMix geo = SplitMix::stream(config_.seed, 7, i);
    const double geo_scale = 0.6 * std::exp(0.05 * geo_scene.normal());
    const double length = geo_scale * std::pow(std::abs(r.range), 0.95) * (1.0 + 0.08 * geo.normal());
    r.distance_geo = heading::geometric_signed_distance(pose_fit_goal_centre(r.range, length, geo),
                                                        Eigen::Vector3d::UnitY());
    return r;
  }

  // The pose fit's estimate of the goal camera's centre in the current view's frame (x right, y
  // down, z forward): the true offset lies within 75 degrees of straight ahead for a positive
  // range and of straight behind for a negative one (the side the label's sign stands for), at
  // the estimated `length`, plus the fit's own position noise. distance_geo is this centre through
  // heading::geometric_signed_distance, so its sign is the estimated side: wrong where the noise
  // carries a near goal across the view, as a real pose fit's would be.
  static Eigen::Vector3d pose_fit_goal_centre(double range, double length, SplitMix& rng) {
    const double bearing = (2.0 * rng.uniform() - 1.0) * 1.309;  // radians, +-75 degrees
    const double side = range < 0 ? -1.0 : 1.0;
    return {length * std::sin(bearing) + 0.3 * rng.normal(), 1.2 + 0.1 * rng.normal(),
            side * length * std::cos(bearing) + 0.3 * rng.normal()};
  }

  // Whether row i's feature row is marked valid.
  bool feature_row_valid(std::size_t i) const noexcept {
    SplitMix rng = SplitMix::stream(config_.seed, 3, i);
    return rng.uniform() >= config_.invalid_feature_rate;
  }

  // The feature values of row i (config().feature_count of them): noisy functions of the label.
  void features(std::size_t i, const SyntheticRow& r, float* out) const {
    SplitMix rng = SplitMix::stream(config_.seed, 4, i);
    const double d = r.range;
    const double h = r.heading * (3.14159265358979 / 180.0);
    for (std::size_t j = 0; j < config_.feature_count; ++j) {
      SplitMix coef = SplitMix::stream(config_.seed, 5, j);  // per-feature shape, same for all rows
      const double a = 0.5 + coef.uniform();
      const double b = coef.normal();
      const double sigma = 0.02 + 0.2 * coef.uniform();
      double basis = 0;
      switch (j % 6) {
        case 0: basis = d / 66.0; break;
        case 1: basis = std::log1p(std::abs(d)) / 2.5; break;
        case 2: basis = (d < 0 ? -1.0 : 1.0) * std::sqrt(std::abs(d)) / 6.0; break;
        case 3: basis = std::sin(h); break;
        case 4: basis = std::cos(h); break;
        default: basis = 0; break;  // pure noise
      }
      out[j] = static_cast<float>(a * basis + b + sigma * rng.normal());
    }
  }

  static std::string feature_name(std::size_t j) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "syn_feature_%03zu", j);
    return buf;
  }

  // The whole table in memory (no features).
  LabelledTable table() const {
    LabelledTable t;
    t.scene_names.reserve(config_.scenes);
    for (std::uint32_t s = 0; s < config_.scenes; ++s) t.scene_names.push_back(scene_name(s));
    t.reserve(config_.rows);
    for (std::size_t i = 0; i < config_.rows; ++i) {
      const SyntheticRow r = row(i);
      t.scene.push_back(r.scene);
      t.range.push_back(r.range);
      t.heading.push_back(r.heading);
      t.heading_pred.push_back(r.heading_pred);
      t.candidates.insert(t.candidates.end(), r.candidates.begin(), r.candidates.end());
      t.distance_geo.push_back(r.distance_geo);
    }
    return t;
  }

 private:
  SyntheticConfig config_;
  std::vector<int> steps_;
  std::vector<int> near_steps_;
};

}  // namespace rasr::fit

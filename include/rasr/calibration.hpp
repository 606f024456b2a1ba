#pragma once
// The per-pair command calibration of RASR: four distance candidates and the frozen heading
// value of one pair in, the PairUAV command out. Pure values, no file I/O; load the released
// configuration with rasr::io::load_calibration() (include/rasr/io/config.hpp).
//
//   rasr::Calibration cal = rasr::io::load_calibration(config_json, heading_json);
//   double c[4] = {c1, c2, c3, c4};
//   rasr::Command cmd = cal.command(c, phi);               // heading_deg, distance_m
//   rasr::Command cmd2 = cal.command(c, phi, "a.jpg", "b.jpg");  // with the self-pair rule
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "rasr/calibrator.hpp"
#include "rasr/command.hpp"
#include "rasr/decoder.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/heading.hpp"
#include "rasr/intervals.hpp"
#include "rasr/span.hpp"
#include "rasr/stacker.hpp"

RASR_EXACT_BEGIN

namespace rasr {

// The image id the self-pair rule compares: the basename after turning '\' into '/' and
// trimming surrounding blanks.
inline std::string_view image_basename(std::string_view path) noexcept {
  while (!path.empty() && (path.front() == ' ' || path.front() == '\t')) path.remove_prefix(1);
  while (!path.empty() && (path.back() == ' ' || path.back() == '\t' || path.back() == '\r' || path.back() == '\n')) {
    path.remove_suffix(1);
  }
  const std::size_t slash = path.find_last_of("/\\");
  return slash == std::string_view::npos ? path : path.substr(slash + 1);
}

// Same source and goal image: the command is (0, 0).
inline bool is_self_pair(std::string_view image_a, std::string_view image_b) noexcept {
  return image_basename(image_a) == image_basename(image_b);
}

template <class Scalar = double>
class BasicCalibration {
 public:
  // Everything one pair went through, for --verbose reports and debugging.
  struct Trace {
    std::size_t bucket = 0;
    Scalar gate = 0;
    Scalar stacked = 0;  // r
    Scalar spread = 0;   // population std of the candidates
    typename RegimeCalibrator<Scalar>::Regime regime;
    Scalar distance = 0;
    Scalar heading = 0;
    bool self_pair = false;
    bool decoded = false;  // the protocol decoder chose the command (set_decoder)
    int label_step = 0;    // its PairUAV step k
  };

  BasicCalibration() = default;
  // The stacker and the calibrator must agree on the number of buckets.
  BasicCalibration(ConvexStacker<Scalar> stacker, RegimeCalibrator<Scalar> regimes, HeadingTransform<Scalar> heading,
                   std::vector<std::string> head_names = {})
      : stacker_(std::move(stacker)),
        regimes_(std::move(regimes)),
        heading_(std::move(heading)),
        head_names_(std::move(head_names)) {
    if (stacker_.buckets() != regimes_.buckets()) {
      throw ConfigError("stacker has " + std::to_string(stacker_.buckets()) + " buckets but params has " +
                        std::to_string(regimes_.buckets()));
    }
    if (!head_names_.empty() && head_names_.size() != stacker_.heads()) {
      throw ConfigError("head_names lists " + std::to_string(head_names_.size()) + " heads but the weights have " +
                        std::to_string(stacker_.heads()) + " columns");
    }
  }

  const ConvexStacker<Scalar>& stacker() const noexcept { return stacker_; }
  const RegimeCalibrator<Scalar>& regimes() const noexcept { return regimes_; }
  const HeadingTransform<Scalar>& heading_transform() const noexcept { return heading_; }
  const std::vector<std::string>& head_names() const noexcept { return head_names_; }
  std::size_t heads() const noexcept { return stacker_.heads(); }

  // The optional protocol decoder (rasr/decoder.hpp, the "decoder" entry of
  // lastmeter_config.json). Not set, or grid_snap: the released grid snaps.
  void set_decoder(DecoderChoice decoder) {
    if (decoder.enabled()) decoder.protocol.validate("decoder");
    decoder_ = std::move(decoder);
  }
  const DecoderChoice& decoder() const noexcept { return decoder_; }

  // The optional calibrated intervals (rasr/intervals.hpp, the "intervals" entry of
  // lastmeter_config.json): command() then fills distance_interval_m and heading_interval_deg.
  // They never change the command's numbers.
  void set_intervals(std::optional<CommandIntervals> intervals) { intervals_ = std::move(intervals); }
  const std::optional<CommandIntervals>& intervals() const noexcept { return intervals_; }

  // Calibrated signed distance (metres, on the command grid) from the candidates. A decoder
  // needs the heading too: with one selected this throws rasr::ConfigError (use command()).
  Scalar distance(Span<Scalar> candidates, Trace* trace = nullptr) const {
    if (decoder_.enabled()) {
      throw ConfigError("the calibration selects the protocol decoder, which decodes distance and heading together: "
                        "use command(candidates, phi)");
    }
    return released_distance(candidates, trace);
  }

  // The continuous (heading, distance) estimate before the snaps: wrap180(scale * phi + bias)
  // and the regime's affine map of the stacked distance; what the protocol decoder decodes.
  std::pair<Scalar, Scalar> continuous_estimate(Span<Scalar> candidates, Scalar phi) const {
    return {continuous_heading(phi), continuous_distance(candidates)};
  }
  Scalar continuous_heading(Scalar phi) const noexcept { return wrap180(phi * heading_.scale + heading_.bias); }
  Scalar continuous_distance(Span<Scalar> candidates) const {
    Trace t;
    released_distance(candidates, &t);
    return regimes_.rule(t.bucket, t.stacked, t.spread).affine(t.stacked);
  }

  // The released stacker + regime calibrator + grid snap, whatever decoder is selected.
  Scalar released_distance(Span<Scalar> candidates, Trace* trace = nullptr) const {
    const std::size_t bucket = stacker_.bucket(candidates);
    const Scalar r = stacker_.combine(candidates, bucket);
    const Scalar spread = candidate_spread(candidates);
    typename RegimeCalibrator<Scalar>::Regime regime;
    const Scalar d = regimes_.rule(bucket, r, spread, &regime)(r);
    if (trace) {
      trace->bucket = bucket;
      trace->gate = stacker_.gate().value(candidates);
      trace->stacked = r;
      trace->spread = spread;
      trace->regime = regime;
      trace->distance = d;
    }
    return d;
  }

  // Transformed heading (degrees) from the frozen heading estimate phi.
  Scalar heading(Scalar phi) const noexcept { return heading_(phi); }

  // The command with its continuous values and candidate spread (status ok). Throws
  // rasr::InputError when a candidate or phi is not finite: no NaN leaves as a command.
  Command command(Span<Scalar> candidates, Scalar phi, Trace* trace = nullptr) const {
    require_finite(candidates, phi);
    Command cmd;
    Trace local;
    Trace* t = trace ? trace : &local;
    cmd.distance_m = static_cast<double>(released_distance(candidates, t));
    cmd.heading_deg = static_cast<double>(heading(phi));
    const Scalar d = regimes_.rule(t->bucket, t->stacked, t->spread).affine(t->stacked);
    cmd.heading_continuous_deg = static_cast<double>(continuous_heading(phi));
    cmd.distance_continuous_m = static_cast<double>(d);
    cmd.candidate_spread_m = static_cast<double>(t->spread);
    if (decoder_.enabled()) {
      const auto r = decoder_.protocol.decode(cmd.heading_continuous_deg, cmd.distance_continuous_m, cmd.heading_deg,
                                              cmd.distance_m);
      cmd.heading_deg = r.heading;
      cmd.distance_m = r.distance;
      t->decoded = r.decoded;
      t->label_step = r.k;
      t->distance = static_cast<Scalar>(cmd.distance_m);
    }
    t->heading = static_cast<Scalar>(cmd.heading_deg);
    if (intervals_) intervals_->apply(cmd, t->regime.bucket, t->regime.positive, t->regime.segment);
    if (!std::isfinite(cmd.heading_deg) || !std::isfinite(cmd.distance_m) || !std::isfinite(cmd.distance_continuous_m)) {
      throw InputError("the calibration gave a non-finite command (heading " + std::to_string(cmd.heading_deg) +
                       ", distance " + std::to_string(cmd.distance_m) + ") from finite inputs");
    }
    return cmd;
  }

  // As above, with the dataset's self-pair rule: identical image ids give (0, 0), status
  // same_view, without reading the candidates.
  Command command(Span<Scalar> candidates, Scalar phi, std::string_view image_a, std::string_view image_b,
                  Trace* trace = nullptr) const {
    if (!is_self_pair(image_a, image_b)) return command(candidates, phi, trace);
    if (trace) {
      *trace = Trace{};
      trace->self_pair = true;
    }
    return Command::same_view();
  }

 private:
  static void require_finite(Span<Scalar> candidates, Scalar phi) {
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      if (!std::isfinite(static_cast<double>(candidates[i]))) {
        throw InputError("distance candidate c" + std::to_string(i + 1) + " is not finite (" +
                         std::to_string(static_cast<double>(candidates[i])) + "): no command");
      }
    }
    if (!std::isfinite(static_cast<double>(phi))) {
      throw InputError("heading estimate phi is not finite (" + std::to_string(static_cast<double>(phi)) +
                       "): no command");
    }
  }

  ConvexStacker<Scalar> stacker_;
  RegimeCalibrator<Scalar> regimes_;
  HeadingTransform<Scalar> heading_;
  std::vector<std::string> head_names_;
  DecoderChoice decoder_;
  std::optional<CommandIntervals> intervals_;
};

using Calibration = BasicCalibration<double>;

}  // namespace rasr

RASR_EXACT_END

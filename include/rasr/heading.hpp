#pragma once
// Heading output transform (RASR step 6) and the circular weighted ensemble that produces phi.
//
// transform(phi) = wrap(snap(scale * phi + bias)) where the snap (optional) is
// round_half_even((v - offset) / step) * step + offset and wrap maps to [-180, 180) exactly as the
// reference: fmod(v + 180, 360) - 180 when v + 180 >= 0, else Python's floor-mod.
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>

#include "rasr/calibrator.hpp"
#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/span.hpp"

RASR_EXACT_BEGIN

namespace rasr {

// Python's float modulo: the result has the sign of the divisor (and +0.0 for a zero result
// with a positive divisor).
template <class Scalar>
Scalar python_mod(Scalar a, Scalar b) noexcept {
  Scalar m = std::fmod(a, b);
  if (m != Scalar(0)) {
    if ((b < Scalar(0)) != (m < Scalar(0))) m += b;
  } else {
    m = std::copysign(Scalar(0), b);
  }
  return m;
}

// Angle in degrees wrapped to [-180, 180), bit-identical with the reference's wrap_deg.
template <class Scalar>
Scalar wrap180(Scalar degrees) noexcept {
  const Scalar shifted = degrees + Scalar(180);
  if (shifted >= Scalar(0)) return std::fmod(shifted, Scalar(360)) - Scalar(180);
  return python_mod(shifted, Scalar(360)) - Scalar(180);
}

// Angle in degrees wrapped to [0, 360).
template <class Scalar>
Scalar wrap360(Scalar degrees) noexcept {
  Scalar m = python_mod(degrees, Scalar(360));
  return m >= Scalar(360) ? Scalar(0) : m;  // -tiny % 360 rounds to 360
}

template <class Scalar = double>
struct HeadingTransform {
  Scalar scale = 1;
  Scalar bias = 0;
  std::optional<Scalar> snap_step;  // no snapping when empty
  Scalar snap_offset = 0;
  bool wrap = true;

  Scalar operator()(Scalar phi) const noexcept {
    Scalar v = phi * scale + bias;
    if (snap_step) v = snap_to_grid(v, *snap_step, snap_offset);
    if (wrap) v = wrap180(v);
    return v;
  }

  void validate(const std::string& where) const {
    if (!std::isfinite(scale) || !std::isfinite(bias) || !std::isfinite(snap_offset)) {
      throw ConfigError(where + ": scale, bias and snap_offset must be finite");
    }
    if (snap_step && (!(*snap_step > 0) || !std::isfinite(*snap_step))) {
      throw ConfigError(where + ": snap_step must be finite and > 0");
    }
  }
};

// Weighted circular mean of headings in degrees, as the reference ensemble computes it:
// (degrees(atan2(sum w*sin, sum w*cos)) + 360) mod 360, a value in [0, 360). Weights must be
// finite, >= 0 (tolerance 1e-12) and sum to 1 (numpy.isclose); throws rasr::InvalidArgument.
template <class Scalar = double>
Scalar circular_mean_deg(Span<Scalar> headings_deg, Span<Scalar> weights) {
  if (headings_deg.size() != weights.size() || headings_deg.empty()) {
    throw InvalidArgument("circular_mean_deg: " + std::to_string(headings_deg.size()) + " headings and " +
                          std::to_string(weights.size()) + " weights");
  }
  constexpr Scalar kPi = Scalar(3.141592653589793238462643383279502884);
  Scalar total = 0, s = 0, c = 0;
  for (std::size_t i = 0; i < weights.size(); ++i) {
    if (!std::isfinite(weights[i]) || weights[i] < Scalar(-1e-12)) {
      throw InvalidArgument("circular_mean_deg: weight " + std::to_string(i) + " must be finite and >= 0");
    }
    total += weights[i];
    const Scalar radians = headings_deg[i] * (kPi / Scalar(180));
    s += std::sin(radians) * weights[i];
    c += std::cos(radians) * weights[i];
  }
  if (std::abs(total - Scalar(1)) > Scalar(1e-8) + Scalar(1e-5)) {
    throw InvalidArgument("circular_mean_deg: weights sum to " + std::to_string(total) + ", not 1");
  }
  const Scalar degrees = std::atan2(s, c) * (Scalar(180) / kPi);
  return wrap360(degrees + Scalar(360));
}

}  // namespace rasr

RASR_EXACT_END

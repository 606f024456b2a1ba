#pragma once
// Regime calibrator (RASR step 5): the stacked distance r gets the affine map of its regime,
// then snaps to the command grid.
//
// Regime = (bucket, sign, spread segment). sign is "pos" when r >= 0. A (bucket, sign) cell may
// carry std cuts: segment = number of cuts <= the population std of the candidates, and the
// segment's parameters replace the cell's. Snap: round_half_even((a*r + c - offset) / step) *
// step + offset, never -0.0 (the reference rounds to an integer, which has no sign).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "rasr/detail/exact.hpp"
#include "rasr/error.hpp"
#include "rasr/stacker.hpp"

RASR_EXACT_BEGIN

namespace rasr {

// Round half to even, as Python's round() and numpy.round. Requires the default rounding mode.
template <class Scalar>
Scalar round_half_even(Scalar x) noexcept {
  return std::nearbyint(x);
}

// x snapped to the grid offset + k*step, k an integer (round half to even). Never -0.0.
template <class Scalar>
Scalar snap_to_grid(Scalar x, Scalar step, Scalar offset = Scalar(0)) noexcept {
  Scalar k = round_half_even((x - offset) / step);
  if (k == Scalar(0)) k = Scalar(0);  // drop the sign of -0.0
  return k * step + offset;
}

// One affine-then-snap rule: snap(scale * r + bias).
template <class Scalar = double>
struct AffineSnap {
  Scalar scale = 1;
  Scalar bias = 0;
  Scalar step = Scalar(2.5);
  Scalar offset = 0;

  Scalar affine(Scalar r) const noexcept { return r * scale + bias; }
  Scalar operator()(Scalar r) const noexcept { return snap_to_grid(affine(r), step, offset); }

  void validate(const std::string& where) const {
    if (!std::isfinite(scale) || !std::isfinite(bias) || !std::isfinite(offset)) {
      throw ConfigError(where + ": scale, bias and offset must be finite");
    }
    if (!(step > 0) || !std::isfinite(step)) throw ConfigError(where + ": step must be finite and > 0");
  }
};

// Std-cut segmentation of one (bucket, sign) cell: params.size() == std_cuts.size() + 1.
template <class Scalar = double>
struct SpreadSegments {
  std::vector<Scalar> std_cuts;
  std::vector<AffineSnap<Scalar>> params;

  std::size_t segment_of(Scalar spread) const noexcept {
    return static_cast<std::size_t>(std::upper_bound(std_cuts.begin(), std_cuts.end(), spread) - std_cuts.begin());
  }

  void validate(const std::string& where) const {
    for (std::size_t i = 0; i < std_cuts.size(); ++i) {
      if (!std::isfinite(std_cuts[i])) throw ConfigError(where + ".std_cuts[" + std::to_string(i) + "] is not finite");
      if (i > 0 && std_cuts[i] < std_cuts[i - 1]) {
        throw ConfigError(where + ".std_cuts must be non-decreasing at [" + std::to_string(i) + "]");
      }
    }
    if (params.size() != std_cuts.size() + 1) {
      throw ConfigError(where + ".params has " + std::to_string(params.size()) + " entries, expected std_cuts + 1 = " +
                        std::to_string(std_cuts.size() + 1));
    }
    for (std::size_t i = 0; i < params.size(); ++i) params[i].validate(where + ".params[" + std::to_string(i) + "]");
  }
};

template <class Scalar = double>
class RegimeCalibrator {
 public:
  // The (bucket, sign) cell: its own rule and optional spread segments.
  struct Cell {
    AffineSnap<Scalar> params;
    std::optional<SpreadSegments<Scalar>> segments;
  };
  // cells[bucket][0] is "pos", cells[bucket][1] is "neg".
  using Cells = std::vector<std::array<Cell, 2>>;

  struct Regime {
    std::size_t bucket = 0;
    bool positive = true;
    std::optional<std::size_t> segment;  // set when the cell is segmented
  };

  struct Result {
    Regime regime;
    Scalar distance = 0;  // snapped
  };

  RegimeCalibrator() = default;
  explicit RegimeCalibrator(Cells cells) : cells_(std::move(cells)) {
    if (cells_.empty()) throw ConfigError("regime calibrator has no buckets");
    for (std::size_t b = 0; b < cells_.size(); ++b) {
      for (int s = 0; s < 2; ++s) {
        const std::string where = "params." + std::to_string(b) + "." + (s == 0 ? "pos" : "neg");
        cells_[b][s].params.validate(where);
        if (cells_[b][s].segments) {
          cells_[b][s].segments->validate("segment_params." + std::to_string(b) + "_" + (s == 0 ? "pos" : "neg"));
        }
      }
    }
  }

  const Cells& cells() const noexcept { return cells_; }
  std::size_t buckets() const noexcept { return cells_.size(); }

  // The rule that applies to r in `bucket` when the candidates' population std is `spread`.
  const AffineSnap<Scalar>& rule(std::size_t bucket, Scalar r, Scalar spread, Regime* regime = nullptr) const {
    if (bucket >= cells_.size()) {
      throw InvalidArgument("bucket " + std::to_string(bucket) + " beyond the calibrator's " +
                            std::to_string(cells_.size()) + " buckets");
    }
    const bool positive = r >= Scalar(0);
    const Cell& cell = cells_[bucket][positive ? 0 : 1];
    if (regime) *regime = Regime{bucket, positive, std::nullopt};
    if (!cell.segments) return cell.params;
    const std::size_t seg = cell.segments->segment_of(spread);
    if (regime) regime->segment = seg;
    return cell.segments->params[seg];
  }

  Result operator()(std::size_t bucket, Scalar r, Scalar spread) const {
    Result result;
    result.distance = rule(bucket, r, spread, &result.regime)(r);
    return result;
  }

 private:
  Cells cells_;
};

}  // namespace rasr

RASR_EXACT_END
